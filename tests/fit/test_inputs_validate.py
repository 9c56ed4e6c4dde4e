"""``wmrsim validate`` checks the ``[fit]`` table as ``wmrsim fit`` reads it (issue 26): every
bad table exits 2 naming the scenario file and the key, and whatever validate accepts,
``prepare_fit`` (everything a fit reads and checks before compiling) accepts too."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from wmrsim.cli import main
from wmrsim.errors import InputError

FIT = Path(__file__).resolve().parents[2] / "scenarios" / "fit"

#: (old, new, the key or file named, what is said): one mutation of trailers_reverse.toml each.
BAD = [
    ('segments = 8', 'segments = "abc"', "fit.segments", "expected \"auto\" or an integer from 1"),
    ('segments = 8', 'segmnets = 8', "fit", "unknown key 'segmnets'"),
    ('"L[0]", ', '"Q[0]", ', "fit.params", "Q"),
    ('segments = 8', 'segments = 8\nhold = ["Lh[9]"]', "fit.hold", "not a free parameter"),
    ('x_2 = 0.02', 'x_9 = 0.02', "fit.sigma.x_9", "neither a state"),
    ('[fit.sigma]', '[fit.columns]\nthta = "theta_2"\n[fit.sigma]', "fit.columns.thta",
     "the mapping would be ignored"),
    ('[fit.sigma]', '[fit.columns]\nv_0 = "speed"\n[fit.sigma]',
     "fit.data = 'trailers_reverse.csv'", "missing column 'speed', which [fit.columns] names "
                                          "for the input v_0"),
    ('[fit.sigma]', '[fit.columns]\nx_2 = { column = "x2", unit = "m" }\n[fit.sigma]',
     "fit.data = 'trailers_reverse.csv'", "missing column 'x2'"),
    ('[fit.sigma]', '[fit.columns]\nx_2 = { column = "x_2", unit = "deg" }\n[fit.sigma]',
     "fit.data = 'trailers_reverse.csv'", "unit mismatch"),
    ('data = ["trailers_reverse.csv"]', 'data = ["nope.csv"]', "fit.data = 'nope.csv'",
     "file not found"),
    ('segments = 8', 'segments = 8\nvalidate = ["nope.csv"]', "fit.validate = 'nope.csv'",
     "file not found"),
    ('segments = 8', 'segments = 8\ntime = "tt"', "fit.data = 'trailers_reverse.csv'",
     "missing time column 'tt'"),
    ('segments = 8', 'segments = 8\ntopics = ["/odom", "/odom"]', "fit.topics",
     "'/odom' is named twice"),
    ('theta_0 = 0.005', 'theta_0 = 0.005\n[fit.bounds]\n"L[0]" = [0, 1e300]', "fit.bounds.L[0][1]",
     "at most 1e+15"),
    ('theta_0 = 0.005', 'theta_0 = 0.005\n[fit.bounds]\n"L[0]" = [0, 1.8e308]',
     "fit.bounds.L[0][1]", "finite"),
    ('theta_0 = 0.005', 'theta_0 = 0.005\n[fit.bounds]\n"L[0]" = [1, 2]', "fit.bounds.L[0]",
     "not strictly inside its bounds"),
    ('theta_0 = 0.005', 'theta_0 = 0.005\n[fit.bounds]\nx_icr = [0, 1]', "fit.bounds.x_icr",
     "not a free parameter"),
    ('x_2 = 0.02\ny_2 = 0.02\ntheta_2 = 0.01\ntheta_0 = 0.005', '', "fit.sigma",
     "expected at least one measured channel"),
    ('[fit.sigma]\nx_2 = 0.02\ny_2 = 0.02\ntheta_2 = 0.01\ntheta_0 = 0.005', '', "fit.sigma",
     "no measured channel"),
    ('x_2 = 0.02', 'x_2 = "0.02 +"', "fit.sigma.x_2", ""),
    ('x_2 = 0.02', 'x_2 = 1e-300', "fit.sigma.x_2", "expected a number from 1e-100 to 1e+100"),
    ('segments = 8', 'segments = 1000', "fit.segments", "each segment needs at least 2 samples"),
    ('data = ["trailers_reverse.csv"]', 'data = ["trailers_reverse.csv"]\nvalidate = ['
     + '"v.csv", ' * 101 + ']', "fit.validate", "101 logs; at most 100"),
]


@pytest.fixture
def scenario(tmp_path):
    f = tmp_path / "trailers_reverse.toml"
    shutil.copy(FIT / "trailers_reverse.toml", f)
    shutil.copy(FIT / "trailers_reverse.csv", tmp_path / "trailers_reverse.csv")
    return f


def test_the_bundled_fit_scenarios_validate(capsys):
    assert main(["validate", str(FIT)]) == 0, capsys.readouterr().err


@pytest.mark.parametrize("old, new, key, what", BAD, ids=[b[1][:30] for b in BAD])
def test_validate_refuses_a_bad_fit_table_naming_file_and_key(scenario, capsys, old, new,
                                                              key, what):
    text = scenario.read_text()
    assert old in text
    scenario.write_text(text.replace(old, new, 1))
    code = main(["validate", str(scenario)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"{scenario}: {key}" in err and what in err, err
    assert "Traceback" not in err


def test_what_validate_accepts_prepare_fit_accepts(scenario):
    """Over the bad mutations and some good ones: load (validate) passing ⇒ prepare_fit
    passing, so ``wmrsim fit`` never meets an input error validate let through."""
    from wmrsim.fit.run import prepare_fit
    from wmrsim.scenario.load import load_scenario

    good = [('segments = 8', 'segments = "auto"'),
            ('[fit.sigma]', '[fit.columns]\nx_2 = { column = "x_2", unit = "m" }\n[fit.sigma]'),
            ('[fit.sigma]', '[fit.columns]\nv_0 = "v_0"\n[fit.sigma]'),
            ('theta_0 = 0.005', 'theta_0 = 0.005\n[fit.bounds]\n"L[0]" = [0.1, "inf"]'),
            ('segments = 8', 'segments = 8\nhold = ["Lh[1]"]')]
    text = scenario.read_text()
    accepted = 0
    for old, new in [(b[0], b[1]) for b in BAD] + good:
        scenario.write_text(text.replace(old, new, 1))
        try:
            load_scenario(scenario)
        except InputError:
            continue
        accepted += 1
        prepare_fit(scenario)
    assert accepted == len(good)


def test_a_mapped_input_column_missing_from_a_log_given_on_the_command_line(scenario,
                                                                             tmp_path):
    """--data replaces [fit] data: the logs it names are checked as strictly."""
    from wmrsim.fit.run import prepare_fit

    scenario.write_text(scenario.read_text().replace(
        "[fit.sigma]", '[fit.columns]\nv_0 = "v_cmd"\n[fit.sigma]'))
    log = tmp_path / "other.csv"
    log.write_text((tmp_path / "trailers_reverse.csv").read_text().replace("v_0 [m/s]",
                                                                           "v_cmd [m/s]"))
    scenario.write_text(scenario.read_text().replace('data = ["trailers_reverse.csv"]',
                                                     'data = ["other.csv"]'))
    prepare_fit(scenario)
    with pytest.raises(InputError, match=r"trailers_reverse\.csv: missing column 'v_cmd', "
                                         r"which \[fit.columns\] names for the input v_0"):
        prepare_fit(scenario, data=tmp_path / "trailers_reverse.csv")


def test_a_start_value_beyond_the_limit_is_refused(tmp_path):
    """A bicycle whose wheelbase is 1e300 m (the model accepts it; the fit cannot scale it)."""
    from wmrsim.scenario.fit_data import MAX_FIT_VALUE

    log = tmp_path / "log.csv"
    log.write_text("t [s], x [m]\n0, 0\n1, 1\n2, 2\n")
    f = tmp_path / "s.toml"
    f.write_text('''
model = "bicycle"
[params]
d = 1e300
[inputs]
v = 1.0
beta_s = 0.1
[simulation]
t_end = 2
[fit]
data = "log.csv"
params = ["d"]
[fit.sigma]
x = 0.01
''')
    from wmrsim.scenario.load import load_scenario

    with pytest.raises(InputError, match=r"s\.toml: fit\.params: the start value d = 1e\+300 "
                                         r".*at most " + re.escape(f"{MAX_FIT_VALUE:g}")):
        load_scenario(f)


def test_an_input_the_fit_cannot_batch_is_refused_at_load(tmp_path):
    """A steering sine from [inputs] (the fit batches tables only): refused when loading,
    naming the input, rather than after validate passed."""
    from wmrsim.scenario.load import load_scenario

    (tmp_path / "log.csv").write_text("t [s], v [m/s], x [m]\n0, 1, 0\n1, 1, 1\n2, 1, 2\n")
    f = tmp_path / "s.toml"
    f.write_text('''
model = "bicycle"
[inputs]
v = { log = "log.csv" }
beta_s = { sine = { amplitude = 0.1, frequency = 0.5 } }
[simulation]
t_end = 2
[fit]
data = "log.csv"
params = ["d"]
[fit.sigma]
x = 0.01
''')
    with pytest.raises(InputError, match=r"s\.toml: inputs\.beta_s: the input beta_s is not in "
                                         r"the log .* a sine"):
        load_scenario(f)
