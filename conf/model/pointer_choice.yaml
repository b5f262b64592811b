# MAPPO actors that choose one of the K PoI slots in view (trainers/models/pointer.py PointerChoice): the
# slot is sampled from the MLP's logits and the action is a squashed Gaussian around that slot's
# waypoint (plus the MLP's correction, if any); the test takes the likeliest slot.
architecture: pointer_choice   # mlp | set | teammates | pointer | pointer_choice | gnn
critic: flat                   # the critic or value of training: flat (MLPs)
correction: true               # the MLP also corrects the chosen slot's waypoint (false: the
                               #   waypoint is the chosen PoI itself; the MLP gives the logits)
mask_covered: false            # a covered slot can be chosen (true: only when every slot is
                               #   covered, so an agent never hovers while a PoI is in view)
choice_logits: flat            # flat (the MLP gives the K logits) | per_slot (one scorer shared by
                               #   the slots reads each slot, its rank and the MLP's context)
