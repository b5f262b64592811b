# MAPPO actors that choose one of the K PoI slots in view (trainers/models.py PointerChoice): the
# slot is sampled from the MLP's logits and the action is a squashed Gaussian around that slot's
# waypoint (plus a free correction); the test takes the likeliest slot.
architecture: pointer_choice   # mlp | set | teammates | pointer | pointer_choice
critic: flat                   # the critic or value of training: flat (MLPs)
