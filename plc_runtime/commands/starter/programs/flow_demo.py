from dataclasses import dataclass

from plc_runtime.program import Program, ScanContext, TagBinder


class FlowDemo(Program):
    @dataclass(frozen=True)
    class Params:                      # set from `params:` in the project file, checked
        gain: float = 5.0              # % per L/min
        ti_s: float = 0.2

    def setup(self, io: TagBinder) -> None:
        self.sp = io.real("spray.flow_sp")                    # read
        self.pv = io.real("spray.flow_pv")
        self.out = io.real("spray.pump_speed", write=True)    # an output of this program
        self.i = 0.0

    def scan(self, ctx: ScanContext) -> None:
        e = self.sp.value - self.pv.value
        self.i += self.params.gain * ctx.dt_s / self.params.ti_s * e
        self.out.value = min(100.0, max(0.0, self.params.gain * e + self.i))
