# The paper's reproduction project (Mustak et al., Tables 2 and 3): one loop on the reference
# plant G(s) = 43956 / (0.0037 s^2 + s), run by `plc-runtime simulate paper-a|paper-b` and
# `plc-runtime report paper`. The controller is chosen per run (programs.cascade.params
# .controller: pid | fuzzy | vufuzzy); all three share the base gains below.
project:
  name: paper-reproduction
  description: Fuzzy PID vs PID on the paper's reference plant
  data_dir: .plc-data-paper

io:
  driver: sim_paper
  params: {u_tag: paper.u, y_tag: paper.y}

tasks:
  - name: loop
    interval_ms: 0.5          # the plant's lag is 3.7 ms; the paper's Simulink runs are continuous
    watchdog_ms: 150
    programs: [loop]

programs:
  - name: loop
    class: paper_loop:PaperLoop
    params:
      controller: fuzzy
      fuzzy:
        # Base gains: the ideal PID of eq. (4) whose continuous closed loop has Table 2's
        # PID figures (peak 5.809, peak time 0.04 s, first reach of 5 at 0.01889 s);
        # rule and solver: plc_runtime/tuning/paper_pid.py. Shared by all three controllers.
        kp0: 0.0027873
        ki0: 0.16932
        kd0: 3.0244e-5
        derivative_on: error    # eq. (1): D of the error (the step's kick included)
        output_upper: .inf
        output_lower: -.inf
        gain_scaling: relative  # dK = Ku * scale * d * K0, d on [-6, 6] from Table 1
        ku: 0.45                # the paper's Ku
        # The fuzzy factors: found by `plc-runtime tune fuzzy paper-a paper-b --write`
        ke: 89.2915
        kec: 2.32678e-05
        kp_scale: 1.25531
        ki_scale: 0.732386
        kd_scale: 0.00514749
        rule_error: pv_minus_sp
      universe:               # vufuzzy: the E universe contracts near the setpoint
        e: {form: power, tau: 0.5, epsilon: 0.1}

comm:
  modbus: {enabled: false}
  opcua: {enabled: false}

tags:
  - {name: paper.r, type: LREAL, access: readwrite, description: Setpoint}
  - {name: paper.y, type: LREAL, description: Plant output}
  - {name: paper.u, type: LREAL, description: Controller output}
  - {name: paper.kp, type: LREAL, description: Kp in use}
  - {name: paper.ki, type: LREAL, unit: 1/s, description: Ki in use}
  - {name: paper.kd, type: LREAL, unit: s, description: Kd in use}
  - {name: paper.dkp, type: LREAL, description: Fuzzy correction of Kp}
  - {name: paper.dki, type: LREAL, unit: 1/s, description: Fuzzy correction of Ki}
  - {name: paper.dkd, type: LREAL, unit: s, description: Fuzzy correction of Kd}
  - {name: paper.e_q, type: LREAL, description: Quantised error}
  - {name: paper.ec_q, type: LREAL, description: Quantised error rate}
  - {name: paper.alpha_e, type: LREAL, description: Contraction-expansion factor of E}
