"""``wmrsim estimate``: a scenario's ``[estimator]`` on its sensors, one line per check."""

from __future__ import annotations

from ._common import EXIT_FAILED, EXIT_OK, _err
from ._process import _enable_cache, _sigterm_unwinds, plot_pool, plot_workers


@_sigterm_unwinds
def cmd_estimate(args) -> int:
    """``wmrsim estimate SCENARIO [--data LOG] [--out DIR]``: a thin shell over
    :func:`wmrsim.scenario.estimate.estimate`; one line per sensor's NIS check (and the NEES
    with the truth, reported), the verdict. Exit 0 when the filter is consistent, 1 when a
    check says it is not (the line names the check) or a figure could not be drawn, 2 bad
    input."""
    # Before anything imports JAX: forked workers draw the figures
    pool = plot_pool(plot_workers(1))
    try:
        return _estimate_command(args, pool)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _estimate_command(args, pool) -> int:
    from ..scenario.estimate import estimate

    _enable_cache()
    res = estimate(args.scenario, args.data, args.out, executor=pool)
    meta = res.meta
    c = meta["consistency"]
    if not args.quiet:
        pct = f"{100 * c['check_level']:.4g} %"
        for name, s in (c.get("sensors") or {}).items():
            if not s.get("updates"):
                print(f"  {name}: no update")
                continue
            lo, hi = s["band"]
            gated = f", {s['gated']} gated" if s.get("gated") else ""
            white = (s.get("whiteness") or {}).get("white")
            print(f"  {name}: mean NIS {s['mean_nis']:.4g} over {s['updates']} updates, "
                  f"{pct} band [{lo:.4g}, {hi:.4g}]{gated}"
                  + ("" if s["inside"] else "  (OUTSIDE)")
                  + ("" if white is not False else "  (NOT WHITE)"))
        n = c.get("nees")
        if n is not None and n.get("mean") is not None:
            lo, hi = n["band"]
            vlo, vhi = n["verdict_band"]
            print(f"  NEES: mean {n['mean']:.4g} over {n['epochs']} epochs (≈ "
                  f"{n['effective']:.3g} independent: {pct} band [{lo:.4g}, {hi:.4g}]"
                  + ("" if n["inside"] else ", outside") + f"); one epoch's band [{vlo:.4g}, "
                  f"{vhi:.4g}]" + ("" if n["verdict_inside"] else "  (OUTSIDE)"))
        tn = meta.get("tuning")
        if tn:
            print(f"  tuning ({tn['message']}; log-likelihood {tn['loglik_start']:.6g} → "
                  f"{tn['loglik']:.6g}):")
            def num(x):
                return "—" if x is None else f"{x:.4g}"

            for q, v in tn["values"].items():
                print(f"    {q}: {num(v['start'])} → {num(v['value'])}, "
                      f"{100 * tn['level']:g} % [{num(v['low'])}, {num(v['high'])}]"
                      + ("" if v["determined"] else "  (NOT DETERMINED by this log)"))
        for note in meta.get("assumed_units") or []:
            print(f"  note: {note}")
        print(f"{meta['scenario']}: {meta['method']} {meta['verdict']} (at "
              f"{100 * meta['level']:g} %: each check at {pct}), log-likelihood "
              f"{meta['loglik']:.6g}, {meta['timing']['wall_s']:.2f} s"
              + (f" -> {res.folder}/" if res.folder else ""))
    if res.verdict != "consistent":
        _err(f"{meta['scenario']}: the {meta['method']} is inconsistent: "
             + "; ".join(meta["reasons"]))
        return EXIT_FAILED
    if meta.get("figures_failed"):
        _err(f"{meta['scenario']}: consistent, but {len(meta['figures_failed'])} figure(s) "
             "could not be drawn (figures_failed in meta.json)")
        return EXIT_FAILED
    return EXIT_OK
