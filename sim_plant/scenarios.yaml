# Scenarios of `plc-runtime simulate NAME` and `plc-runtime report paper` (loaded by
# sim_plant/scenarios.py, which documents every key). Times in s from the start of the run;
# every run starts from rest (pump off, line empty) on the virtual clock.
#
# project: default = the spray project (hmi_tags.yaml or --config), paper = plc_runtime/default_project/paper.yaml
# events:  write {tag: value} (a client write) | fault {sensor, code} | clog {fraction,
#          section | nozzles} | speed {kmh} | speed_profile {points | field_pass}
# measure: step | recovery | rate | fault (what is measured, see sim_plant/scenarios.py)
# goals:   metric: {max: x} | {min: x} | {abs_max: x}, optionally controllers: [...]

paper-a:
  description: >-
    Paper Table 2: setpoint step to 5 on G(s) = 43956/(0.0037 s^2 + s), no disturbance
  project: paper
  controllers: [pid, fuzzy, vufuzzy]
  duration_s: 2.0
  events:
    - {t: 0.0, write: {paper.r: 5.0}}
  measure: {kind: step, pv: paper.y, setpoint: paper.r, u: paper.u, t_step: 0.0,
            final_is_setpoint: true}
  columns: [paper.kp, paper.ki, paper.kd, paper.dkp, paper.dki, paper.dkd, paper.e_q,
            paper.ec_q, paper.alpha_e]
  goals:
    overshoot_pct: {max: 5.0, controllers: [fuzzy, vufuzzy]}
  paper:   # Table 2 (peak, peak time, "rest time": the first reach of the final value)
    pid: {peak: 5.809, peak_time_s: 0.04, rest_time_s: 0.01889, final: 5.0}
    fuzzy: {peak: 5.538, peak_time_s: 0.03, rest_time_s: 0.0168, final: 5.0}

paper-b:
  description: >-
    Paper Table 3, "with external interference": step to 5, then at t = 2 s a second
    setpoint step to 15 (the final value of Table 3); measured on the second step
  project: paper
  controllers: [pid, fuzzy, vufuzzy]
  duration_s: 4.0
  events:
    - {t: 0.0, write: {paper.r: 5.0}}
    - {t: 2.0, write: {paper.r: 15.0}}
  measure: {kind: step, pv: paper.y, setpoint: paper.r, u: paper.u, t_step: 2.0,
            final_is_setpoint: true}
  columns: [paper.kp, paper.ki, paper.kd, paper.dkp, paper.dki, paper.dkd, paper.e_q,
            paper.ec_q, paper.alpha_e]
  goals:
    overshoot_pct: {max: 3.5, controllers: [fuzzy, vufuzzy]}
    overshoot_paper_pct: {max: 3.5, controllers: [fuzzy, vufuzzy]}
  paper:   # Table 3 (its times 2.04 / 2.018 s and 2.03 / 2.016 s, here from the step at 2 s)
    pid: {peak: 16.618, peak_time_s: 0.04, rest_time_s: 0.018, final: 15.0}
    fuzzy: {peak: 16.076, peak_time_s: 0.03, rest_time_s: 0.016, final: 15.0}

flow-step:
  description: >-
    Spray plant, flow mode: flow setpoint step 4 -> 6 L/min (2.1 -> 4.7 bar) at t = 5 s,
    all sections open; measured on the true boom flow
  project: default
  duration_s: 10.0
  events:
    - {t: 5.0, write: {spray.flow_sp: 6.0}}
  measure: {kind: step, pv: sim.flow_true, setpoint: spray.flow_target, u: spray.pump_speed,
            t_step: 5.0, final_window_s: 1.0}
  goals: {overshoot_pct: {max: 5.0}, settling_time_s: {max: 3.0},
          steady_state_error: {abs_max: 0.03}}

section-switch:
  description: >-
    Spray plant, flow mode at 4 L/min: section 3 closes at t = 4 s (the target follows the
    open width, 2.67 L/min) and opens again at t = 8 s
  project: default
  duration_s: 12.0
  events:
    - {t: 4.0, write: {spray.section_3_on: false}}
    - {t: 8.0, write: {spray.section_3_on: true}}
  measure: {kind: recovery, pv: sim.flow_true, setpoint: spray.flow_target,
            u: spray.pump_speed, band: 0.05}
  goals: {recovery_max_s: {max: 2.0}}

clogging:
  description: >-
    Spray plant, flow mode at 4 L/min: the 4 nozzles of section 2 clog by half at t = 4 s
    (17 % less flow at the same pressure), nozzle 1 blocks completely at t = 9 s
  project: default
  duration_s: 14.0
  events:
    - {t: 4.0, clog: {fraction: 0.5, section: 2}}
    - {t: 9.0, clog: {fraction: 1.0, nozzles: [1]}}
  measure: {kind: recovery, pv: sim.flow_true, setpoint: spray.flow_target,
            u: spray.pump_speed, band: 0.05}
  goals: {recovery_max_s: {max: 2.0}}

field-run:
  description: >-
    Spray plant, rate mode at 200 L/ha: from rest to 2.5 km/h, a 20 s pass, a headland turn
    at 1.5 km/h (sprayed), a second pass, a stop (sim_plant.ground.field_pass); the rate is
    counted while the robot moves at or above spray.min_speed (0.5 km/h)
  project: default
  duration_s: 56.0
  events:
    - {t: 0.0, write: {spray.rate_mode: true}}
    - {t: 0.0, speed_profile: {field_pass: {}}}
  measure: {kind: rate, pv: sim.flow_true, setpoint: spray.flow_target, u: spray.pump_speed,
            rate: sim.rate_true, rate_target: spray.rate_sp, speed: robot.speed,
            min_speed: spray.min_speed, band: 0.05}
  goals: {rate_within_5pct_share: {min: 0.95}}

sensor-fault:
  description: >-
    Spray plant, flow mode at 4 L/min: the pressure transducer's wire breaks at t = 4 s (raw
    32767), is repaired at t = 7 s, the operator acknowledges at t = 8 s
  project: default
  duration_s: 12.0
  events:
    - {t: 4.0, fault: {sensor: pressure, code: 2}}
    - {t: 7.0, fault: {sensor: pressure, code: 0}}
    - {t: 8.0, write: {spray.alarm_ack: true}}
  measure: {kind: fault, pv: sim.flow_true, setpoint: spray.flow_target, u: spray.pump_speed,
            fault_at: 4.0, ack_at: 8.0, band: 0.05}
  columns: [spray.spraying, alarm.pressure_sensor, pid.pressure.State]
  goals: {stop_time_s: {max: 0.1}, recovery_after_ack_s: {max: 3.0}}
