project: {name: st-demo}
io: {driver: none}
tasks:
  - {name: main, interval_ms: 100, programs: [demo]}
programs:
  - name: demo
    source: st/demo.st
    pins: {run: demo.run, sp: demo.sp, pv: demo.pv, delay: demo.delay, out: demo.out,
           ready: demo.ready, starts: demo.starts, elapsed: demo.elapsed, total: demo.total}
tags:
  - {name: demo.run, type: BOOL, access: readwrite}
  - {name: demo.sp, type: REAL, access: readwrite, initial: 40.0}
  - {name: demo.pv, type: REAL, access: readwrite}
  - {name: demo.delay, type: TIME, access: readwrite, initial: T#2s}
  - {name: demo.out, type: REAL, safe: 0.0}
  - {name: demo.ready, type: BOOL}
  - {name: demo.starts, type: INT}
  - {name: demo.elapsed, type: TIME}
  - {name: demo.total, type: DINT, retain: true}
