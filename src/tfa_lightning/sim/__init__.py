"""The simulated tabletop: world, objects, robot, camera, expert, disturbances, gym env."""

import gymnasium

ENV_ID = "TFATabletop-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="tfa_lightning.sim.env:TabletopEnv")
