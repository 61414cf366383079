"""Study step ``correlation``: helisym against UH-60A flight test (issue #12, first part).

Runs :func:`helisym.correlation.correlate` on two shipped cases within the study's time budget:
the level-flight trims of Ballin's Fig. B1 (the flight-test points and GenHel on the paper's Fig. 1
quantities) and the hover lateral step of Fig. D1 (File 201; the paper's Fig. 10 with flight
data), both helisym models (the study's configuration, ``ctx.model_options``). The full set of
shipped cases (the Kaplita sideslips and all nine App. D transients) is ``helisym correlate``.

Writes ``correlation.json`` (the fixed schema of :mod:`helisym.correlation`), ``correlation.md``
and one figure per case, and returns the report section.
"""
from __future__ import annotations

__all__ = ["FILES", "CASES", "run"]

#: Shipped cases of the step (paths relative to ``helisym/data/flight_test``).
CASES = ("ballin_b1.csv", "ballin_d/ballin_d1.csv")
#: Files written by this step.
FILES = ("correlation.json", "correlation.md", "correlation_ballin_b1.png", "correlation_ballin_d1.png")


def run(ctx, od) -> list[str]:
    """Run the step; returns the markdown section of the report."""
    from helisym.correlation import DATA_DIR, correlate, write_outputs
    from helisym.model.parallel import available_cores

    # the two cases in two processes where there are two cores (the same metrics as one process
    # on one OpenBLAS thread, docs/correlation.md; make study sets one)
    res = ctx.cached(("correlation", CASES), lambda: correlate(
        [DATA_DIR / c for c in CASES], aircraft=ctx.aircraft,
        model_options=dict(ctx.model_options), workers=available_cores(len(CASES))),
        timing="correlation")
    lines = write_outputs(res, od, title="Correlation with UH-60A flight test (Ballin Fig. B1 and Fig. D1)",
                          level=2)
    return lines + ["The full set of shipped cases (Kaplita's sideslips, the nine App. D transients): "
                    "`helisym correlate --out DIR` (docs/correlation.md).", ""]
