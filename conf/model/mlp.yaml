# Flat MLP actors and critics on the whole observation (the default): their weights are tied to
# the N and M they were trained on.
architecture: mlp              # mlp | set | teammates | pointer | pointer_choice | gnn
critic: flat                   # the critic or value of training: flat (MLPs; set: model=set only)
