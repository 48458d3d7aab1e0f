"""What a run did: :class:`RunSummary`, returned by ``resim.run(..., return_summary=True)``."""

from dataclasses import dataclass


@dataclass
class RunSummary:
    """Counts, wall times [s] and the worst water balance of a run."""

    steps: int
    pressure_solves: int
    reports: int
    pressure_seconds: float
    transport_seconds: float
    output_seconds: float
    total_seconds: float
    max_balance_relative: float
    failures: int
    conservation_error: float = 0.0
    conservative: bool = True
    effects: tuple = ()
    terms: tuple = ()
    limit_counts: dict = None
    nonlinear_iterations: int = 0
    finished_already: bool = False   # a restart found the run finished and changed nothing

    def text(self):
        """The summary as the few lines ``resim run`` prints."""
        if self.finished_already:
            return (f"the run is already finished ({self.reports} reports, {self.steps} "
                    "transport steps); nothing to continue, the file is unchanged")
        limits = ", ".join(f"{name} {count}" for name, count in
                           sorted((self.limit_counts or {}).items(), key=lambda kv: -kv[1]))
        return (f"effects: {', '.join(self.effects) or 'none'}; terms built: "
                f"{', '.join(self.terms)}\n"
                f"steps limited by: {limits or 'none'}; nonlinear iterations "
                f"{self.nonlinear_iterations}\n"
                f"{self.steps} transport steps, {self.pressure_solves} pressure solves, "
                f"{self.reports} reports; wall {self.total_seconds:.2f} s = pressure "
                f"{self.pressure_seconds:.2f} + transport {self.transport_seconds:.2f} + output "
                f"{self.output_seconds:.2f} s; max |water balance| = "
                f"{self.max_balance_relative:.2e} of the pore volume; {self.failures} retried steps; "
                f"{self._conservation()}")

    def _conservation(self):
        if self.conservative:
            return (f"conservation error {self.conservation_error:.2e} of the throughput (flux "
                    "form: the linear solve's round-off, taken by the BHP wells)")
        return (f"largest volume correction {self.conservation_error:.2e} (not a flux form: the "
                "operator's rate imbalance absorbed by the BHP wells, or the pressure-level "
                "shift of a closed compressible reservoir)")
