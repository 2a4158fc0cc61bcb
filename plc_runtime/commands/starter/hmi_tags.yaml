# A plc-runtime project, written by `plc-runtime init`: one flow loop on the simulated spray
# plant (a pump feeding a boom whose sections stay open: this project declares no section
# tags, so nothing closes them). Check it with `plc-runtime check`, test it with `pytest`,
# run it with `plc-runtime run`. `plc-runtime schema` gives your editor the file's schema.
project:
  name: flow-demo
  data_dir: .plc-data           # retained values, certificates, history (relative to here)

io:
  driver: sim                   # the simulated spray plant; `stub` or `none` for no plant

tasks:
  - name: main
    interval_ms: 10
    programs: [flow]

programs:
  - name: flow
    class: flow_demo:FlowDemo   # programs/flow_demo.py beside this file
    params: {gain: 5.0, ti_s: 0.2}

comm:
  modbus: {port: 5020}          # 127.0.0.1 only, unless you set host
  opcua: {endpoint: "opc.tcp://127.0.0.1:4840/plc"}

tags:
  - name: spray.flow_sp
    type: REAL
    unit: L/min
    range: [0, 12]
    access: readwrite
    retain: true
    initial: 4.0
    description: Boom flow setpoint
    modbus: {table: holding_register, address: 0}
  - name: spray.flow_pv
    type: REAL
    unit: L/min
    range: [0, 15]
    description: Measured boom flow (the sim driver writes it)
    modbus: {table: input_register, address: 0}
  - name: spray.pressure_pv
    type: REAL
    unit: bar
    range: [0, 10]
    description: Measured line pressure (the sim driver writes it)
    modbus: {table: input_register, address: 2}
  - name: spray.pump_speed
    type: REAL
    unit: "%"
    range: [0, 100]
    safe: 0.0
    description: Pump drive command (the program writes it; 0 in STOP and FAULT)
    modbus: {table: input_register, address: 4}
