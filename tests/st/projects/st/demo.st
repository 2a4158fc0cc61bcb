(* A small ST program for the harness tests: a start/stop latch, an on-delay, a counter,
   and a proportional output clamped to 0..100 %. *)
PROGRAM demo
VAR_INPUT
    run : BOOL;
    sp : REAL := 40.0;
    pv : REAL;
    delay : TIME := T#2s;
END_VAR
VAR_OUTPUT
    out : REAL;
    ready : BOOL;
    starts : INT;
    elapsed : TIME;
END_VAR
VAR RETAIN
    total : DINT;
END_VAR
VAR
    t : TON;
    edge : R_TRIG;
    gain : REAL := 2.5;
END_VAR
t(IN := run, PT := delay);
ready := t.Q;
elapsed := t.ET;
edge(CLK := run);
IF edge.Q THEN
    starts := starts + 1;
    total := total + 1;
END_IF;
IF ready THEN
    out := LIMIT(MN := 0.0, IN := gain * (sp - pv), MX := 100.0);
ELSE
    out := 0.0;
END_IF;
END_PROGRAM
