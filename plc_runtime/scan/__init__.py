"""The scan core: cyclic tasks over the process image, IEC 61131 style.

``engine`` (tasks, the cycle, overruns, the watchdog, RUN/STOP/FAULT), ``clock`` (real and
virtual clocks in integer nanoseconds), ``scanstats`` (scan-time and lateness statistics)
and ``retain`` (retentive memory on disk).

Rule: imports the floors below (image, program, project, io), never the runners, comm or
the command line.
"""
