description: >
  The topic contract end to end: a synthetic publisher of every contract topic, the bag
  recorder and the contract checker (which ends the run). Used by the main job until the
  simulator and policy nodes exist, and by the launcher's tests.
nodes:
  - name: demo
    cmd: [contract_demo_publisher]
    ros_args: [-p, "seed:=${seed}", -p, "rate_hz:=20.0"]
  - name: recorder
    cmd: [python, "${repo}/scripts/record_bag.py", "${run_dir}/bag"]
  - name: check
    cmd: [contract_check, --expect-demo, "${seed}", --count, "40", --timeout, "60"]
    required: false
connected:
  - {topic: /sim/step, publishers: 1, subscribers: 2}
  - {topic: /camera/semantic, publishers: 1, subscribers: 2}
connect_timeout: 60
