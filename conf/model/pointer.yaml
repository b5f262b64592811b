# Flat MLP actors that point at the PoIs in view (trainers/models/pointer.py PointerActorNet): the action
# heads for a softmax-weighted mix of the K PoI slots' offsets, plus a free correction.
architecture: pointer          # mlp | set | teammates | pointer | pointer_choice | gnn
critic: flat                   # the critic or value of training: flat (MLPs)
