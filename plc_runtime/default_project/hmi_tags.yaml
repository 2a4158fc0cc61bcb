# plc-runtime project file: the single source of truth for tags, tasks, programs and comm.
# Validate with `plc-runtime check`; editors can use `plc-runtime schema`.
#
# The default project: a small spraying robot (6 m boom, 3 sections of 4 ISO 110-01 nozzles)
# on the simulated plant, run by the spray cascade (programs/spray_cascade.py): a fuzzy PID
# flow loop over a PID_Compact pressure loop.
#
# Modbus map (0-based; the runtime's own tags sit from 9000):
#   coils              0-9 operator commands, 20-29 pid.pressure commands, 30-39 pid.flow
#   discrete inputs    0-9 spraying and valves, 10-19 alarms, 20 pid.pressure.Error
#   holding registers  0-19 setpoints and limits, 40-59 pid.pressure, 60-79 pid.flow,
#                      100-119 simulation controls
#   input registers    0-19 process values, 20-29 raw analog words, 40-59 pid.pressure
#                      status, 60-89 pid.flow status, 100-119 simulated true values
project:
  name: spray-robot
  description: Pesticide-spraying robot, cascade flow/pressure control on a simulated plant
  data_dir: .plc-data
  retain_interval_ms: 1000

io:
  driver: sim
  params:
    seed: 1
    speed_profile: [[0.0, 0.0], [2.0, 2.0]]   # from rest to 2 km/h in 2 s, then held

tasks:
  - name: main
    interval_ms: 10
    watchdog_ms: 150
    overrun: skip
    programs: [cascade]

programs:
  - name: cascade
    class: spray_cascade:SprayCascade
    params:
      flow_controller: fuzzy        # fuzzy | vufuzzy (variable universe)
      pressure_every: 4             # the pressure loop runs every 4th scan (40 ms),
      flow_every: 8                 # the outer flow loop every 8th (80 ms), interleaved
      feedforward: true             # pressure setpoint from the nozzle law q = K sqrt(p)
      flow_pid:                     # output: flow correction, L/min
        kp0: 0.3
        ki0: 2.0
        kd0: 0.0
        ke: 5.0
        kec: 0.8
        ku: 0.45
        gain_scaling: relative      # dK = Ku * scale * d * K0; scale < 1/(6 Ku) keeps K > 0
        kp_scale: 0.35
        ki_scale: 0.35
        derivative_on: measurement
        output_upper: 5.0
        output_lower: -5.0
      pressure_controller: pidcompact
      pressure_pid:                 # PV bar (from the raw word), output pump speed %
        Gain: 15.0
        Ti: 0.2
        Td: 0.0
        InputPerOn: true            # Input_PER = io.pressure_raw: 32767 (wire break) is an error
        InputScaling: {UpperPointIn: 27648, LowerPointIn: 0, UpperPointOut: 10.0, LowerPointOut: 0.0}
        InputUpperLimit: 11.0
        InputLowerLimit: -1.0
        OutputUpperLimit: 100.0
        OutputLowerLimit: 0.0
        ActivateRecoverMode: false  # error reaction: inactive, output 0 (pump off)
        SetSubstituteOutput: true
        SubstituteOutput: 0.0
        FineTuneHysteresis: 0.05    # bar, 5 sigma of the transducer noise (relay of fine tuning)
      pressure_max_bar: 5.8         # below the relief valve (6 bar): 6.67 L/min at most
      section_width_m: [2.0, 2.0, 2.0]
      nozzles_per_section: [4, 4, 4]
      nozzle_lpm_at_3bar: 0.40      # ISO 10625 size 01 (orange)
      section_compensation: true
      reference_lags_s: [0.28, 0.1]   # expected lag of the flow reading (loop, flowmeter)
      speed_lead_s: 0.2             # rate mode: the target anticipates the speed
      startup_hold_s: 1.0           # flow correction held while the pump comes up,
      section_hold_s: 0.3           # and while the line settles after a section switch

instances:
  - name: pressure_pid
    type: PIDCompact
    program: cascade
    description: Inner loop, line pressure -> pump speed
    pins:
      Setpoint: spray.pressure_sp
      Input: spray.pressure_pv
      Input_PER: io.pressure_raw
      Output: spray.pump_speed
      State: pid.pressure.State
      Error: pid.pressure.Error
      ErrorBits: pid.pressure.ErrorBits
      Warning: pid.pressure.Warning
      Mode: pid.pressure.Mode
      ModeActivate: pid.pressure.ModeActivate
      ErrorAck: pid.pressure.ErrorAck
      ManualEnable: pid.pressure.ManualEnable
      ManualValue: pid.pressure.ManualValue
      Gain: pid.pressure.Gain
      Ti: pid.pressure.Ti
      Td: pid.pressure.Td
      SUT_State: pid.pressure.SUT_State
      TIR_State: pid.pressure.TIR_State
      ProgressStatus: pid.pressure.ProgressStatus
  - name: flow_pid
    type: FuzzyPID
    program: cascade
    description: Outer loop, boom flow -> pressure setpoint (fuzzy self-tuning PID)
    pins:
      Setpoint: spray.flow_target
      Input: spray.flow_pv
      Output: pid.flow.Output
      Kp0: pid.flow.Kp0
      Ki0: pid.flow.Ki0
      Kd0: pid.flow.Kd0
      Kp: pid.flow.Kp
      Ki: pid.flow.Ki
      Kd: pid.flow.Kd
      dKp: pid.flow.dKp
      dKi: pid.flow.dKi
      dKd: pid.flow.dKd
      e_q: pid.flow.e_q
      ec_q: pid.flow.ec_q
      FuzzyEnable: pid.flow.FuzzyEnable
      ManualEnable: pid.flow.ManualEnable
      ManualValue: pid.flow.ManualValue

comm:
  modbus:
    host: 127.0.0.1
    port: 5020
    unit_id: 1
    word_order: big
  opcua:
    endpoint: opc.tcp://127.0.0.1:4840/plc
    namespace: urn:plc-runtime:spray-robot
    security: [none]
    anonymous: read

tags:
  # --- operator commands (coils)
  - name: spray.enable
    type: BOOL
    access: readwrite
    retain: true
    initial: true
    description: Spraying enabled; FALSE is the safe stop (pump off, sections closed)
    modbus: {table: coil, address: 0}
  - name: spray.rate_mode
    type: BOOL
    access: readwrite
    retain: true
    initial: false
    description: TRUE - flow setpoint from the application rate, ground speed and boom width
    modbus: {table: coil, address: 1}
  - name: spray.alarm_ack
    type: BOOL
    access: readwrite
    description: Acknowledge alarms (write TRUE; the program writes FALSE back)
    modbus: {table: coil, address: 2}
  - name: spray.section_1_on
    type: BOOL
    access: readwrite
    retain: true
    initial: true
    description: Section 1 (left, 2 m) switched on by the operator
    modbus: {table: coil, address: 3}
  - name: spray.section_2_on
    type: BOOL
    access: readwrite
    retain: true
    initial: true
    description: Section 2 (middle, 2 m) switched on by the operator
    modbus: {table: coil, address: 4}
  - name: spray.section_3_on
    type: BOOL
    access: readwrite
    retain: true
    initial: true
    description: Section 3 (right, 2 m) switched on by the operator
    modbus: {table: coil, address: 5}

  # --- setpoints and limits (holding registers)
  - name: spray.flow_sp
    type: REAL
    unit: L/min
    range: [0, 12]
    access: readwrite
    retain: true
    initial: 4.0
    description: Boom flow setpoint, all sections open (used when rate_mode is FALSE)
    modbus: {table: holding_register, address: 0}
    history: true
  - name: spray.rate_sp
    type: REAL
    unit: L/ha
    range: [0, 1000]
    access: readwrite
    retain: true
    initial: 200.0
    description: Target application rate (used when rate_mode is TRUE)
    modbus: {table: holding_register, address: 2}
  - name: spray.min_speed
    type: REAL
    unit: km/h
    range: [0, 10]
    access: readwrite
    retain: true
    initial: 0.5
    description: Rate mode - below this ground speed the sections close
    modbus: {table: holding_register, address: 4}
  - name: spray.pressure_high_limit
    type: REAL
    unit: bar
    range: [0, 10]
    access: readwrite
    retain: true
    initial: 6.0
    description: Pressure-high alarm limit (the relief valve cracks at 6 bar)
    modbus: {table: holding_register, address: 6}
  - name: spray.pressure_low_limit
    type: REAL
    unit: bar
    range: [0, 10]
    access: readwrite
    retain: true
    initial: 1.0
    description: Pressure-low alarm limit (while spraying)
    modbus: {table: holding_register, address: 8}
  - name: spray.bypass_pct
    type: REAL
    unit: "%"
    range: [0, 100]
    access: readwrite
    retain: true
    initial: 25.0
    description: Bypass (agitation return) valve opening
    modbus: {table: holding_register, address: 10}

  # --- process values (input registers)
  - name: spray.flow_pv
    type: REAL
    unit: L/min
    range: [0, 15]
    description: Measured boom flow
    modbus: {table: input_register, address: 0}
    history: true
  - name: spray.pressure_sp
    type: REAL
    unit: bar
    range: [0, 10]
    description: Pressure setpoint from the flow loop
    modbus: {table: input_register, address: 2}
  - name: spray.pressure_pv
    type: REAL
    unit: bar
    range: [0, 10]
    description: Measured line pressure
    modbus: {table: input_register, address: 4}
    history: true
  - name: spray.pump_speed
    type: REAL
    unit: "%"
    range: [0, 100]
    safe: 0.0
    description: Pump drive command
    modbus: {table: input_register, address: 6}
  - name: robot.speed
    type: REAL
    unit: km/h
    range: [0, 20]
    description: Ground speed of the robot
    modbus: {table: input_register, address: 8}
  - name: spray.flow_target
    type: REAL
    unit: L/min
    range: [0, 15]
    description: Flow setpoint in use (from flow_sp or the rate, over the open width)
    modbus: {table: input_register, address: 10}
    history: true
  - name: spray.rate_pv
    type: REAL
    unit: L/ha
    range: [0, 1000]
    description: Measured application rate (flow over open width and ground speed)
    modbus: {table: input_register, address: 12}
  - name: spray.flow_ref
    type: REAL
    unit: L/min
    range: [0, 15]
    description: Flow the measurement should show now (target through the expected loop lag)
    modbus: {table: input_register, address: 16}
  - name: spray.open_width_m
    type: REAL
    unit: m
    range: [0, 6]
    description: Width being sprayed (open sections)
    modbus: {table: input_register, address: 14}

  # --- raw analog words (input registers)
  - name: io.pressure_raw
    type: INT
    description: Pressure transducer word, 0..27648 = 0..10 bar, 32767 = wire break
    modbus: {table: input_register, address: 20}
  - name: io.flow_raw
    type: INT
    description: Flowmeter word, 0..27648 = 0..10 L/min, 32767 = wire break
    modbus: {table: input_register, address: 21}

  # --- spraying state and valves (discrete inputs)
  - name: spray.spraying
    type: BOOL
    safe: false
    description: Spraying (enabled, a section open, flow target above 0)
    modbus: {table: discrete_input, address: 0}
  - name: spray.section_1
    type: BOOL
    safe: false
    description: Section 1 valve command, TRUE = open
    modbus: {table: discrete_input, address: 1}
  - name: spray.section_2
    type: BOOL
    safe: false
    description: Section 2 valve command, TRUE = open
    modbus: {table: discrete_input, address: 2}
  - name: spray.section_3
    type: BOOL
    safe: false
    description: Section 3 valve command, TRUE = open
    modbus: {table: discrete_input, address: 3}

  # --- alarms (discrete inputs)
  - name: alarm.active
    type: BOOL
    description: Any alarm below is active
    modbus: {table: discrete_input, address: 10}
  - name: alarm.pressure_high
    type: BOOL
    description: Pressure above the high limit for 1 s
    modbus: {table: discrete_input, address: 11}
  - name: alarm.pressure_low
    type: BOOL
    description: Pressure below the low limit for 2 s while spraying
    modbus: {table: discrete_input, address: 12}
  - name: alarm.flow_deviation
    type: BOOL
    description: Flow more than 10 % off its target for 2 s while spraying
    modbus: {table: discrete_input, address: 13}
  - name: alarm.sensor_fault
    type: BOOL
    description: A sensor reads overflow/underflow (wire break); latched until acknowledged
    modbus: {table: discrete_input, address: 14}
  - name: alarm.pressure_sensor
    type: BOOL
    description: Pressure transducer fault - spraying stopped; latched until acknowledged
    modbus: {table: discrete_input, address: 15}
  - name: alarm.flow_sensor
    type: BOOL
    description: Flowmeter fault - pressure control only; latched until acknowledged
    modbus: {table: discrete_input, address: 16}
  - name: alarm.pressure_loop
    type: BOOL
    description: Pressure PID inactive (a failed tuning, an error reaction or Mode 0) - spraying stopped until it runs again
    modbus: {table: discrete_input, address: 17}

  # --- pid.pressure: the PIDCompact of the pressure loop
  - name: pid.pressure.ModeActivate
    type: BOOL
    access: readwrite
    description: Rising edge switches to Mode (self-resetting)
    modbus: {table: coil, address: 20}
  - name: pid.pressure.ErrorAck
    type: BOOL
    access: readwrite
    description: Acknowledge errors (self-resetting)
    modbus: {table: coil, address: 21}
  - name: pid.pressure.ManualEnable
    type: BOOL
    access: readwrite
    description: TRUE - manual mode, output = ManualValue
    modbus: {table: coil, address: 22}
  - name: pid.pressure.Mode
    type: INT
    range: [0, 4]
    access: readwrite
    retain: true
    initial: 3
    description: Mode to switch to at ModeActivate (0 inactive, 1 pretuning, 2 fine tuning, 3 automatic, 4 manual)
    modbus: {table: holding_register, address: 40}
  - name: pid.pressure.Gain
    type: REAL
    unit: "%/bar"
    range: [0, 1000]
    access: readwrite
    retain: true
    initial: 15.0
    description: Proportional gain in use
    modbus: {table: holding_register, address: 42}
  - name: pid.pressure.Ti
    type: REAL
    unit: s
    range: [0, 1000]
    access: readwrite
    retain: true
    initial: 0.2
    description: Integral time in use (0 - no integral action)
    modbus: {table: holding_register, address: 44}
  - name: pid.pressure.Td
    type: REAL
    unit: s
    range: [0, 100]
    access: readwrite
    retain: true
    initial: 0.0
    description: Derivative time in use (0 - no derivative action)
    modbus: {table: holding_register, address: 46}
  - name: pid.pressure.ManualValue
    type: REAL
    unit: "%"
    range: [0, 100]
    access: readwrite
    description: Pump speed in manual mode
    modbus: {table: holding_register, address: 48}
  - name: pid.pressure.State
    type: INT
    range: [0, 5]
    description: 0 inactive, 1 pretuning, 2 fine tuning, 3 automatic, 4 manual, 5 substitute output
    modbus: {table: input_register, address: 40}
  - name: pid.pressure.ErrorBits
    type: DWORD
    description: PID_Compact error bits (0002h - invalid Input_PER, wire break)
    modbus: {table: input_register, address: 42}
  - name: pid.pressure.Warning
    type: DWORD
    description: PID_Compact warning bits
    modbus: {table: input_register, address: 44}
  - name: pid.pressure.SUT_State
    type: INT
    description: Pretuning phase (100, 200, 300; 9900 done, 1 failed)
    modbus: {table: input_register, address: 46}
  - name: pid.pressure.TIR_State
    type: INT
    description: Fine-tuning phase (300, 400, 500; 9900 done, 1 failed)
    modbus: {table: input_register, address: 47}
  - name: pid.pressure.ProgressStatus
    type: REAL
    unit: "%"
    range: [0, 100]
    description: Progress of the running tuning phase
    modbus: {table: input_register, address: 48}
  - name: pid.pressure.Error
    type: BOOL
    description: An error is pending or unacknowledged (ErrorBits not 0)
    modbus: {table: discrete_input, address: 20}

  # --- pid.flow: the fuzzy PID of the flow loop
  - name: pid.flow.FuzzyEnable
    type: BOOL
    access: readwrite
    retain: true
    initial: true
    description: TRUE - fuzzy gain adaptation on; FALSE - plain PID on the base gains
    modbus: {table: coil, address: 30}
  - name: pid.flow.ManualEnable
    type: BOOL
    access: readwrite
    description: TRUE - the pressure setpoint is ManualValue (the flow loop tracks it)
    modbus: {table: coil, address: 31}
  - name: pid.flow.Kp0
    type: REAL
    range: [0, 100]
    access: readwrite
    retain: true
    initial: 0.3
    description: Base proportional gain (L/min per L/min)
    modbus: {table: holding_register, address: 60}
  - name: pid.flow.Ki0
    type: REAL
    unit: 1/s
    range: [0, 1000]
    access: readwrite
    retain: true
    initial: 2.0
    description: Base integral gain
    modbus: {table: holding_register, address: 62}
  - name: pid.flow.Kd0
    type: REAL
    unit: s
    range: [0, 100]
    access: readwrite
    retain: true
    initial: 0.0
    description: Base derivative gain
    modbus: {table: holding_register, address: 64}
  - name: pid.flow.ManualValue
    type: REAL
    unit: bar
    range: [0, 10]
    access: readwrite
    description: Pressure setpoint in manual mode
    modbus: {table: holding_register, address: 66}
  - name: pid.flow.Output
    type: REAL
    unit: L/min
    range: [-5, 5]
    description: Flow loop output (correction added to the target before the nozzle law)
    modbus: {table: input_register, address: 60}
  - name: pid.flow.Kp
    type: REAL
    description: Proportional gain in use (Kp0 + dKp)
    modbus: {table: input_register, address: 62}
  - name: pid.flow.Ki
    type: REAL
    unit: 1/s
    description: Integral gain in use (Ki0 + dKi)
    modbus: {table: input_register, address: 64}
  - name: pid.flow.Kd
    type: REAL
    unit: s
    description: Derivative gain in use (Kd0 + dKd)
    modbus: {table: input_register, address: 66}
  - name: pid.flow.dKp
    type: REAL
    description: Fuzzy correction of Kp
    modbus: {table: input_register, address: 68}
  - name: pid.flow.dKi
    type: REAL
    unit: 1/s
    description: Fuzzy correction of Ki
    modbus: {table: input_register, address: 70}
  - name: pid.flow.dKd
    type: REAL
    unit: s
    description: Fuzzy correction of Kd
    modbus: {table: input_register, address: 72}
  - name: pid.flow.e_q
    type: REAL
    range: [-6, 6]
    description: Quantised error the rules saw (Ke e)
    modbus: {table: input_register, address: 74}
  - name: pid.flow.ec_q
    type: REAL
    range: [-6, 6]
    description: Quantised error rate the rules saw (Kec de/dt)
    modbus: {table: input_register, address: 76}

  # --- simulation: fault injection and true values (the sim I/O driver)
  - name: sim.fault_pressure
    type: INT
    range: [0, 3]
    access: readwrite
    description: Pressure transducer fault (0 none, 1 stuck, 2 wire break, 3 drift)
    modbus: {table: holding_register, address: 100}
  - name: sim.fault_flow
    type: INT
    range: [0, 3]
    access: readwrite
    description: Flowmeter fault (0 none, 1 stuck, 2 wire break, 3 drift)
    modbus: {table: holding_register, address: 101}
  - name: sim.clog_nozzle
    type: INT
    range: [0, 12]
    access: readwrite
    description: Nozzle 1..12 that sim.clog_pct sets (0 - all)
    modbus: {table: holding_register, address: 102}
  - name: sim.clog_pct
    type: REAL
    unit: "%"
    range: [0, 100]
    access: readwrite
    description: Clogging of that nozzle (0 clean .. 100 blocked)
    modbus: {table: holding_register, address: 104}
  - name: sim.speed_cmd
    type: REAL
    unit: km/h
    range: [0, 10]
    access: readwrite
    initial: 2.0
    description: New ground speed (reached at 1 km/h per s)
    modbus: {table: holding_register, address: 106}
  - name: sim.pressure_true
    type: REAL
    unit: bar
    range: [0, 10]
    description: True line pressure
    modbus: {table: input_register, address: 100}
  - name: sim.flow_true
    type: REAL
    unit: L/min
    range: [0, 15]
    description: True boom flow
    modbus: {table: input_register, address: 102}
  - name: sim.pump_speed_actual
    type: REAL
    unit: "%"
    range: [0, 100]
    description: Actual pump speed (after the drive lag)
    modbus: {table: input_register, address: 104}
  - name: sim.rate_true
    type: REAL
    unit: L/ha
    range: [0, 1000]
    description: True application rate over the open width
    modbus: {table: input_register, address: 106}
