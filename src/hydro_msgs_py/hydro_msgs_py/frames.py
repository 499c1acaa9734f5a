"""Frame ids of the contract (REP-105)."""

MAP = 'map'
ODOM = 'odom'
BASE_LINK = 'base_link'
CAMERA = 'camera_semantic_optical'
BEV = 'base_link'  # the BEV map is agent-centred and agent-aligned
