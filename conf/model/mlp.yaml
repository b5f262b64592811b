# Flat MLP actors and critics on the whole observation (the default): their weights are tied to
# the N and M they were trained on.
architecture: mlp              # mlp | set
critic: flat                   # MADDPG's critic: flat (MLPs on the observations; set: model=set only)
