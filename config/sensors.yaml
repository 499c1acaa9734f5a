# Semantic sensors (hydro_crowd_sim.core.sensors_config.SensorsConfig.load()); every key is
# required and a value outside its range fails at load naming the key and the range.

camera:                  # first-person semantic camera g^t (core/camera.py)
  width: 64              # px                                             [8, 1024]
  height: 64             # px                                             [8, 1024]
  hfov_deg: 90.0         # horizontal field of view, degrees              [10, 170]
  eye_height: 1.5        # camera height above the ground, m              [0.1, 3]
  pitch_deg: 10.0        # downward tilt of the optical axis (lens shift, see camera.py) [-45, 45]
  max_range: 30.0        # m: farther objects and ground are 'unknown'/'sky' [1, 200]
  near: 0.05             # m: surfaces nearer than this are clipped       [0.001, 1]

bev:                     # agent-centred, agent-aligned BEV map m^t (core/bev.py)
  width: 64              # px (columns, body y: image left = agent's left) [8, 1024]
  height: 64             # px (rows, body x: image up = agent's forward)  [8, 1024]
  resolution: 0.125      # m per pixel                                    [0.01, 2]
  goal_radius_px: 1.5    # radius of the goal marker, px                  [0.5, 16]
  draw_agent: true       # draw the agent's own box (class 'agent') at the centre

prisms:                  # heights of the label map's extruded static classes, m
  building_height: 8.0   # [0.1, 100]
  obstacle_height: 1.0   # [0.05, 20]
  vegetation_height: 1.2 # [0.05, 30]
