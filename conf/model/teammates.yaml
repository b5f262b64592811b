# Flat MLP actors that read every teammate's observation after their own (trainers/models/teammates.py
# TeammateView: what a connected team shares over its links), flat critics as with mlp.
architecture: teammates        # mlp | set | teammates | pointer | pointer_choice | gnn
critic: flat                   # the critic or value of training: flat (MLPs)
