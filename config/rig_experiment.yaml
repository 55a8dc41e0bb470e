# clot_ros rig model "experiment envelope" (physics v3, issue 21): the default, config/rig.yaml,
# under the name it had while it was an overlay (docs/model.md, "Physics v3").
extends: rig.yaml
