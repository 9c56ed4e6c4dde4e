"""``wmrsim fit``: a scenario's parameters fitted to logs, one line per estimate."""

from __future__ import annotations

import sys

from ..errors import InputError
from ._common import EXIT_FAILED, EXIT_OK, _err
from ._process import _enable_cache, _sigterm_unwinds, plot_pool, plot_workers


@_sigterm_unwinds
def cmd_fit(args) -> int:
    """``wmrsim fit SCENARIO --data LOG``: a thin shell over :func:`wmrsim.fit.run.fit`; one
    summary line per parameter and combination, the verdict. Exit 0 converged (and the
    residuals match the stated noise), 1 a misfit or a failed fit, 2 bad input."""
    # Before anything imports JAX: forked workers draw the figures (matplotlib imported there
    # while this process imports JAX and compiles the fit)
    pool = plot_pool(plot_workers(1))
    try:
        return _fit_command(args, pool)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _fit_command(args, pool) -> int:
    from ..fit.run import fit

    _enable_cache()
    data = [d for group in (args.data or []) for d in group.split(",") if d] or None
    check = [d for group in (args.validate or []) for d in group.split(",") if d] or None
    seg = args.segments
    if seg is not None and seg != "auto":
        try:
            seg = int(seg)
        except ValueError:
            raise InputError(f"--segments {seg!r}: expected an integer ≥ 1 or auto",
                             "--segments") from None
    res = fit(args.scenario, data, args.params, args.out, segments=seg, validate=check,
              executor=pool)
    rep = res.report
    for w in rep.get("warnings") or []:
        print(f"wmrsim: warning: {w}", file=sys.stderr)
    if not args.quiet:
        for name, p in rep["parameters"].items():
            unit = f" {p['unit']}" if p.get("unit") else ""
            if p.get("estimate") is None:
                print(f"  {name}: not seen apart by the data (held at {p['held_at']:.6g}{unit})")
            elif p.get("ci95") is None:
                print(f"  {name} = {p['estimate']:.6g}{unit} (no interval: {rep['status']})")
            else:
                lo, hi = (f"{v:.6g}" if v is not None else "?" for v in p["ci95"])
                flag = "  (at its bound)" if p.get("at_bound") else "" if p["determined"] \
                    else "  (poorly determined)"
                print(f"  {name} = {p['estimate']:.6g}{unit}, 95 % CI [{lo}, {hi}]{flag}")
        for c in rep.get("combinations") or []:
            se = f" ± {c['se']:.3g} (SE)" if c.get("se") is not None else ""
            print(f"  {c['expression']} = {c['value']:.6g}{se}  (determined; "
                  f"{c['held']} held)")
        for v in rep.get("validation") or []:
            print(f"  held-out {v['log']}: χ²/N = {v['chi2_per_sample']:.3g}, "
                  + ", ".join(f"{c} fit {m['fit_percent']:.1f} %" for c, m in
                              v["channels"].items() if m.get("fit_percent") is not None)
                  + ("" if v["passed"] else "  (FAILED)"))
        for note in rep.get("assumed_units") or []:
            print(f"  note: {note}")
        t = rep["timing"]
        g = rep.get("goodness_of_fit") or {}
        rv = g.get("residual_variance")
        print(f"{rep['scenario']}: fit {rep['status']}: {rep['message']}; cost {rep['cost']:.6g}"
              + (f", residual variance {rv:.4g}" if rv is not None else "")
              + f", {t['wall_s']:.2f} s (compile {t['compile_s']:.2f} s)"
              + (f" -> {res.folder}/" if res.folder else ""))
    if rep["status"] != "converged":
        _err(f"{rep['scenario']}: fit {rep['status']}: {rep['message']}")
        return EXIT_FAILED
    if rep.get("figures_failed"):            # the results are written; a figure is not
        _err(f"{rep['scenario']}: fit converged, but {len(rep['figures_failed'])} figure(s) "
             "could not be drawn (figures_failed in fit.json)")
        return EXIT_FAILED
    return EXIT_OK
