# How the simulator runs (hydro_crowd_sim.core.sim.SimConfig.load()); every key required.
dt: 0.1                      # s, simulation step                      [0.001, 1]
mode: free                   # free (deformable pedestrians) | rigid (yaw = heading, rest box) | turn_only (rest box) | gait_only (yaw = heading)
react_to_agent: true         # pedestrians avoid the agent
with_agent: true             # false: crowd only (the Rigid Body Collision experiment)
density: 1.0                 # rho, pedestrians per m^2 of walkable area [0, 10]; null: scenario N
max_waypoints: 8             # route length per pedestrian slot         [2, 64]
respawn: true                # finished pedestrians get a new route (density held)
count_crowd_contacts: true   # count pedestrian-pedestrian contact onsets
