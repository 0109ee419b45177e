"""Parameter files: parsing, validation errors, overrides and the FleCSPH dialect."""

import math
import re
import warnings

import pytest

from flecsph.core.config import (
    ConfigWarning,
    dump_config,
    load_config,
    parse_text,
    run_config_model,
)
from flecsph.core.errors import ConfigError

NATIVE_SOD = """\
# Sod shock tube, native keys
dimension = 1
generator = sodtube
generator.sodtest_num = 1
generator.lattice_nx = 400
kernel = wendland_c2
eos = ideal
eos.gamma = 1.4
viscosity = monaghan
viscosity.alpha = 1.0
sph.eta = 1.5
sph.variable_h = yes
time.initial_dt = 0.001
time.final_time = 0.2
time.cfl_factor = 0.3
time.adaptive = yes
output.prefix = sod_evolution
output.h5data_every = 20
output.initial_data_prefix = sodtube_t1
boundary.periodic_x = yes
"""

FLECSPH_SOD = """\
#
# Sod tube test #1 in FleCSPH's own key names
#
  initial_data_prefix = "sodtube_t1"
  lattice_nx = 400        # particle lattice linear dimension
  poly_gamma = 1.4        # polytropic index
  sodtest_num  = 1        # which test to generate
  eos_type = "ideal fluid"
  sph_viscosity = "artificial_viscosity"
  sph_viscosity_alpha = 1.0

  sph_kernel = "Wendland C2"
  sph_eta = 1.5
  sph_variable_h = yes
  initial_dt = 0.001
  final_time = 0.2
  timestep_cfl_factor = 0.3
  adaptive_timestep = true
  out_h5data_every = 20
  output_h5data_prefix = "sod_evolution"
  periodic_boundary_x = yes
"""


#: what FLECSPH_SOD means to FleCSPH beyond NATIVE_SOD: its defaults (thermokinetic
#: formulation, box 3 x 1 x 1, no diagnostics, exact gravity sum) and its sodtube's
#: lattice_nx rounded to 3k + 1 with spacing L / 3k (k = 133: flecsph's 399)
FLECSPH_SOD_MEANS = """\
formulation = thermokinetic
generator.lattice_nx = 399
generator.box_width = 1.0
generator.box_height = 1.0
output.diagnostic_every = 0
gravity.theta = 0.0
"""


def test_flecsph_file_validates_to_the_native_config_with_flecsphs_meanings(write):
    native = load_config(write(NATIVE_SOD.replace("generator.lattice_nx = 400\n", "") + FLECSPH_SOD_MEANS,
                               "native.par"))
    flecsph = load_config(write(FLECSPH_SOD, "flecsph.par"),
                          ["dimension=1", "generator=sodtube"])
    assert flecsph == native
    assert native.kernel.kind == "wendland_c2"
    assert native.eos.gamma == 1.4
    assert flecsph.generator.lattice_nx == 399


def test_dump_round_trips(write):
    cfg = load_config(write(NATIVE_SOD))
    again = load_config(write(dump_config(cfg), "dumped.par"))
    assert again == cfg


def test_comments_quotes_and_booleans():
    entries = parse_text('a = "x # not a comment"  # comment\nb = \'yes\'\n\n  # only comment\n', "f.par")
    assert [(e.key, e.value, e.line) for e in entries] == [("a", "x # not a comment", 1), ("b", "yes", 2)]


def test_defaults_fill_everything_but_dimension(write):
    cfg = load_config(write("dimension = 3\n"))
    assert cfg.kernel.kind == "wendland_c4"  # FleCSPH's default kernel
    assert cfg.eos.kind == "ideal"
    assert cfg.tree.curve == "morton"
    with pytest.raises(ConfigError, match="missing key 'dimension'"):
        load_config(write("kernel = cubic_spline\n"))


def test_set_overrides_and_names_its_source(write):
    path = write(NATIVE_SOD)
    cfg = load_config(path, ["eos.gamma=1.6667", "time.final_time=0.1"])
    assert cfg.eos.gamma == pytest.approx(1.6667) and cfg.time.final_time == 0.1
    with pytest.raises(ConfigError, match=r"--set: eos\.gama = '2'.*did you mean 'eos\.gamma'"):
        load_config(path, ["eos.gama=2"])


@pytest.mark.parametrize(
    "text, pattern",
    [
        # unknown key, with the nearest valid key
        ("dimension = 1\nkernal = cubic_spline\n", r"run\.par:2: kernal = 'cubic_spline': unknown key 'kernal' \(did you mean 'kernel'\?\)"),
        ("dimension = 1\ntime.final_tme = 1\n", r"run\.par:2: .*unknown key 'time\.final_tme' \(did you mean 'time\.final_time'\?\)"),
        # unknown kind, with the list of installed kinds
        ("dimension = 1\nkernel = wendlnd_c4\n", r"run\.par:2: .*unknown kernel kind 'wendlnd_c4' \(did you mean 'wendland_c4'\?\); installed kernel kinds: .*cubic_spline"),
        # an option the kind does not have
        ("dimension = 1\neos = ideal\neos.K = 3\n", r"run\.par:3: eos\.K = '3': eos 'ideal' has no option 'K'; its options: gamma"),
        # wrong type
        ("dimension = 1\neos.gamma = fast\n", r"run\.par:2: eos\.gamma = 'fast': eos\.gamma: Input should be a valid number"),
        ("dimension = two\n", r"run\.par:1: dimension = 'two': dimension: Input should be a valid integer"),
        # out of bounds
        ("dimension = 1\neos.gamma = 0.5\n", r"run\.par:2: eos\.gamma = '0\.5': eos\.gamma: Input should be greater than 1"),
        ("dimension = 4\n", r"run\.par:1: dimension = '4': dimension: Input should be less than or equal to 3"),
        ("dimension = 1\ntime.cfl_factor = -1\n", r"run\.par:2: .*time\.cfl_factor: Input should be greater than or equal to 0\.0001"),
        # duplicate key
        ("dimension = 1\neos.gamma = 1.4\neos.gamma = 1.5\n", r"run\.par:3: duplicate key 'eos\.gamma' \(first set at .*run\.par:2\)"),
        # a line without '='
        ("dimension = 1\nkernel wendland_c4\n", r"run\.par:2: expected 'key = value', got 'kernel wendland_c4' \(no '='\)"),
        # a value that is missing, and a quote that does not end
        ("dimension =\n", r"run\.par:1: dimension has no value"),
        ("dimension = 1\noutput.prefix = 'abc\n", r"run\.par:2: output\.prefix: unterminated quoted value"),
        # options before their kind is known are checked against the default kind
        ("dimension = 1\ngenerator.sodtest_num = 1\n", r"run\.par:2: .*set 'generator = <kind>' to select a generator"),
        # a component that does not support the dimension
        ("dimension = 1\ngenerator = sodtube\ngenerator.sodtest_num = 7\n", r"run\.par:3: .*sodtest_num: Input should be less than or equal to 6"),
    ],
)
def test_bad_input_is_named(write, text, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_config(write(text))


def test_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match=r"nothere\.par: no such parameter file"):
        load_config(tmp_path / "nothere.par")
    with pytest.raises(ConfigError, match="is a directory"):
        load_config(tmp_path)
    binary = tmp_path / "binary.par"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match=r"binary\.par:1: not UTF-8 text: byte 0xff at column 1"):
        load_config(binary)


def test_flecsph_keys_reach_their_component_or_warn_by_name(write):
    text = "dimension = 2\nsph_kernel = 'cubic spline'\nairfoil_size = 2.0\n"
    with pytest.warns(ConfigWarning, match=r"run\.par:3: airfoil_size = '2\.0': FleCSPH key airfoil_size is "
                                           r"not used by any selected component \(no force selected\); ignored"):
        load_config(write(text))
    cfg = load_config(write(text + "external_force_type = airfoil\n"))
    assert [f.kind for f in cfg.force] == ["airfoil"] and cfg.force[0].airfoil_size == 2.0
    # a key that is not FleCSPH's is still unknown, with a hint
    with pytest.raises(ConfigError, match=r"run\.par:3: airfoil_sizes = '2\.0': unknown key 'airfoil_sizes' "
                                          r"\(did you mean 'airfoil_size'\?\)"):
        load_config(write(text.replace("airfoil_size", "airfoil_sizes")))


def test_flecsph_generator_key_unused_by_the_generator_warns(write):
    text = "dimension = 1\ngenerator = sodtube\nsedov_blast_energy = 1.0\n"
    with pytest.warns(ConfigWarning, match=r"run\.par:3.*sedov_blast_energy is not used by generator 'sodtube'"):
        load_config(write(text))


def test_flecsph_repeated_key_last_wins_with_a_warning(write):
    # FleCSPH's own KH_2d.par sets box_length twice; FleCSPH keeps the last.
    text = "dimension = 2\ngenerator = sodtube\nbox_length = 1.5\nbox_length = 1.0\n"
    with pytest.warns(ConfigWarning, match="last value wins"):
        cfg = load_config(write(text))
    assert cfg.generator.box_length == 1.0


@pytest.mark.parametrize("written, kind", [("Wendland C4", "wendland_c4"), ("CUBIC SPLINE", "cubic_spline"),
                                            ("quintic spline", "quintic_spline"), ("sinc", "sinc")])
def test_flecsph_kernel_names(write, written, kind):
    cfg = load_config(write(f"sph_kernel = '{written}'\n"), ["dimension=3"])
    assert cfg.kernel.kind == kind


def test_flecsph_eos_names(write):
    cfg = load_config(write("eos_type = polytropic\npoly_gamma = 2.0\n"), ["dimension=3"])
    assert cfg.eos.kind == "polytrope" and cfg.eos.gamma == 2.0
    cfg = load_config(write("eos_type = 'white dwarf'\n"), ["dimension=3"])
    assert cfg.eos.kind == "white_dwarf"


def test_flecsph_booleans_follow_flecsph(write):
    cfg = load_config(write("periodic_boundary_x = yes\nperiodic_boundary_y = true\nperiodic_boundary_z = no\n"),
                      ["dimension=3"])
    assert (cfg.boundary.periodic_x, cfg.boundary.periodic_y, cfg.boundary.periodic_z) == (True, True, False)


def test_run_config_has_one_union_per_slot():
    schema = run_config_model().model_json_schema()
    kernel = schema["properties"]["kernel"]
    # a discriminated union over every installed kernel kind
    assert "discriminator" in str(kernel) or "oneOf" in str(kernel)
    assert {"dimension", "kernel", "eos", "viscosity", "generator", "time", "output", "sph", "tree",
            "boundary"} <= set(schema["properties"])


def test_sinc_index_is_a_runtime_option(write):
    cfg = load_config(write("sph_kernel = sinc\nsph_sinc_index = 6\n"), ["dimension=2"])
    assert cfg.kernel.n == 6
    assert cfg.component("kernel").args() == (6.0,)


def test_a_flecsph_boolean_that_is_neither_yes_nor_no_is_an_error():
    with pytest.raises(ConfigError, match=r"<text>:1: thermokinetic_formulation = 'maybe': 'maybe' is not yes/no"):
        load_config(text="thermokinetic_formulation = maybe\ndimension = 1\n")
    assert load_config(text="thermokinetic_formulation = no\ndimension = 1\n").formulation.kind == "standard"
    assert load_config(text="thermokinetic_formulation = yes\ndimension = 1\n").formulation.kind == "thermokinetic"


# ---------------------------------------------------------------------------
# issue 10: every value run uses is validated by check, one located line per problem

SOD1 = "dimension = 1\ngenerator = sodtube\n"

FINITE_KEYS = [
    "sph.eta", "sph.smoothing_length", "time.initial_dt", "time.cfl_factor", "time.initial_time",
    "time.final_time", "output.h5data_dt", "eos.gamma", "gravity.G", "gravity.theta",
    "generator.box_length", "generator.box_width", "generator.box_height",
    "viscosity.alpha", "viscosity.beta", "viscosity.epsilon",
]


@pytest.mark.parametrize("key", FINITE_KEYS)
@pytest.mark.parametrize("value", ["inf", "-inf", "nan", "1e-320", "1e308", "4.9e-324", "1e400"])
def test_no_float_option_takes_inf_nan_denormals_or_1e308(write, key, value):
    path = write(SOD1 + f"{key} = {value}\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}:3: {key} = {value!r}: {key}: "), msg


@pytest.mark.parametrize("text, message", [
    ("force = walls\nforce.walls.x_lo = nan\n", "force.walls.x_lo: Input should be a finite number"),
    ("force = uniform_gravity\nforce.uniform_gravity.g = 1e300\n",
     "force.uniform_gravity.g: 1e+300 is out of range: a number is 0 or between 1e-100 and 1e+100"),
    ("kernel = sinc\nkernel.n = inf\n", "kernel.n: Input should be a finite number"),
    ("eos = polytrope\neos.K = 1e-320\n", "eos.K: 1e-320 is out of range"),
    ("eos.gamma = 11\n", "eos.gamma: Input should be less than or equal to 10"),
    ("sph.eta = 0.01\n", "sph.eta: Input should be greater than or equal to 0.05"),
    ("time.final_time = 1e31\n", "time.final_time: Input should be less than or equal to 1" + "0" * 30),
    ("output.h5data_every = 99999999999999999999999\n",
     "output.h5data_every: 99999999999999999999999 is out of range: an integer option is at most 2^63 - 1"),
])
def test_component_and_section_floats_are_finite_and_bounded(write, text, message):
    path = write(SOD1 + text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert message in str(err.value) and f"{path}:" in str(err.value)


@pytest.mark.parametrize("prefix, reason", [
    (".", "names a folder, not a file name prefix"),
    ("..", "names a folder, not a file name prefix"),
    ("out/.", "names a folder, not a file name prefix"),
    ("out/", "ends with '/'"),
    ("/", "ends with '/'"),
    (".hidden", "would write hidden files (.hidden.h5part)"),
    ("a" * 5000, "output.prefix is 5000 bytes long; at most 1024"),
    ("a" * 216, "a path component of 216 bytes; at most 215"),
    ("d" * 256 + "/x", "a path component of 256 bytes; at most 255"),
])
def test_unsafe_output_prefixes_are_refused_with_their_line(write, prefix, reason):
    path = write(SOD1 + f"output.prefix = {prefix}\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}:3: output.prefix = ") and reason in msg and "\n" not in msg, msg


@pytest.mark.parametrize("value", ["x\x00y", "x\x01y", "x\x1b[2Jy", "x\u2028y", "x\x7fy"])
def test_control_characters_in_values_are_refused_at_their_line(write, value):
    path = write(SOD1 + f"output.prefix = {value}\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(err.value) == (f"{path}:3: output.prefix = {value!r}: the value holds the control "
                              f"character {value[1]!r}")


def test_safe_prefixes_and_new_keys_are_accepted_and_dumped(write):
    cfg = load_config(write(SOD1 + "output.prefix = out/sod\noutput.checkpoint_dir = /tmp/ckpt/\n"
                                   "input.allow_external = yes\n"))
    assert cfg.output.prefix == "out/sod" and cfg.output.checkpoint_dir == "/tmp/ckpt/"
    assert cfg.input.allow_external is True
    text = dump_config(cfg)
    assert "output.checkpoint_dir = /tmp/ckpt/\n" in text and "input.allow_external = yes\n" in text
    again = load_config(text=text)
    assert again == cfg
    default = load_config(text=SOD1)
    assert default.output.checkpoint_dir is None and default.input.allow_external is False
    assert "input.allow_external = no\n" in dump_config(default)
    schema = run_config_model().model_json_schema()
    props = {name: model["properties"] for name, model in schema["$defs"].items()}
    assert "checkpoint_dir" in props["OutputOptions"] and "allow_external" in props["InputOptions"]


def test_cli_describes_and_schemas_the_new_keys(capsys):
    from flecsph.drivers.cli import main

    assert main(["schema"]) == 0
    out = capsys.readouterr().out
    assert '"checkpoint_dir"' in out and '"allow_external"' in out


def test_particle_count_beyond_the_machine_is_refused_with_the_figure(write):
    from flecsph.core.particles import machine_memory

    path = write("dimension = 2\ngenerator = sodtube\ngenerator.lattice_nx = 3000\n"
                 "generator.box_width = 1e4\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    # 1000 rows of 3e6 particles in 2D: ~3e9 particles > 2^31
    # 10^7 rows of 1000 centre particles and 2 x 125 outside, in 2D
    assert msg == (f"{path}:4: generator.box_width = '1e4': generator.box_width = 10000.0, "
                   "generator.lattice_nx = 3000: about 1.2e+10 particles, more than the 2.15e+09 "
                   "(2^31) a run can hold")
    # below 2^31 but beyond this machine's memory (x 1300 B per particle in 2D)
    have = machine_memory()
    n = int(1.5 * have / 1300)
    side = int(math.sqrt(n))
    path = write(f"dimension = 2\ngenerator = sedov\ngenerator.lattice_nx = {min(side, 100_000)}\n"
                 f"generator.box_width = {max(1.0, n / min(side, 100_000)**2):.6g}\n", name="big.par")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert re.search(r"big\.par:[34]: .*: about [0-9.e+]+ particles, ~[0-9.]+ GiB, more than this "
                     r"machine's [0-9.]+ GiB$", msg), msg
    assert f"{have / 2**30:.3g} GiB" in msg


def test_particle_count_within_bounds_is_accepted(write):
    cfg = load_config(write("dimension = 1\ngenerator = sodtube\ngenerator.lattice_nx = 100000\n"))
    assert cfg.generator.lattice_nx == 100000


def test_missing_initial_data_is_located(write):
    path = write("dimension = 1\n\ninitial_data = nowhere.h5part\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(err.value) == f"{path}:3: initial_data = nowhere.h5part: no such file"


def test_several_problems_give_one_located_line_each(write):
    path = write("dimension = 1\ngenerator = sodtube\nsph.eta = nan\ntime.initial_dt = inf\n"
                 "output.prefix = out/\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    lines = sorted(str(err.value).split("\n"))
    assert [ln.split(": ", 1)[0] for ln in lines] == [f"{path}:3", f"{path}:4", f"{path}:5"]
    assert "sph.eta: Input should be a finite number" in lines[0]
    assert "time.initial_dt: Input should be a finite number" in lines[1]
    assert "ends with '/'" in lines[2]


# ---------------------------------------------------------------------------
# the parser: '\n' ends a line, nothing else


@pytest.mark.parametrize("odd", ["\f", "\v", "\u2028", "\u2029", "\x85", "\x1c", "\x1d", "\x1e", "\r"])
def test_unicode_line_breaks_in_comments_are_no_line_breaks(write, odd):
    cfg = load_config(write(f"dimension = 1  # one{odd}sph.eta = nan{odd}\n# x{odd}key = 1\n"
                            f"generator = sodtube\n"))
    assert cfg.sph.eta == 1.5 and cfg.generator.kind == "sodtube"


def test_bom_and_crlf_are_accepted(tmp_path):
    path = tmp_path / "bom.par"
    path.write_bytes(b"\xef\xbb\xbf# comment\r\ndimension = 2\r\ngenerator = sodtube\r\n")
    cfg = load_config(path)
    assert cfg.dimension == 2 and cfg.generator.kind == "sodtube"
    assert load_config(text="\ufeffdimension = 3\n").dimension == 3


def test_non_utf8_bytes_name_their_line_and_column(tmp_path):
    path = tmp_path / "latin1.par"
    path.write_bytes(b"dimension = 1\n# caf\xe9\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(err.value) == (f"{path}:2: not UTF-8 text: byte 0xe9 at column 6 "
                              "(invalid continuation byte)")


def test_fifo_device_directory_and_huge_files_are_refused_at_once(tmp_path):
    import os
    import time

    fifo = tmp_path / "fifo.par"
    os.mkfifo(fifo)
    start = time.monotonic()
    with pytest.raises(ConfigError) as err:
        load_config(fifo)
    assert str(err.value) == f"{fifo}: is a FIFO, not a regular file: a parameter file must be a regular file"
    with pytest.raises(ConfigError) as err:
        load_config("/dev/zero")
    assert str(err.value) == ("/dev/zero: is a character device, not a regular file: a parameter file "
                              "must be a regular file")
    with pytest.raises(ConfigError, match="is a directory, not a parameter file"):
        load_config(tmp_path)
    huge = tmp_path / "huge.par"
    with open(huge, "wb") as fh:
        fh.truncate(16 * 2**20 + 1)  # sparse: nothing is written
    with pytest.raises(ConfigError) as err:
        load_config(huge)
    assert str(err.value) == f"{huge}: 16777217 bytes; a parameter file has at most 16 MiB"
    assert time.monotonic() - start < 5


def test_check_refuses_what_the_validation_refuses(write, capsys):
    """check and run share load_config: every rule above is in validation, not only in run."""
    from flecsph.drivers.cli import main

    path = write(SOD1 + "time.initial_time = 1e-320\n")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == (f"flecsph: error: {path}:3: time.initial_time = '1e-320': time.initial_time: "
                   "1e-320 is out of range: "
                   "a number is 0 or between 1e-100 and 1e+100 in magnitude\n")
    assert main(["run", str(path)]) == 2
    assert capsys.readouterr().err == err


def test_a_repeated_set_wins_like_a_repeated_file_key():
    from flecsph.core.config import load_config

    cfg = load_config(text="dimension = 1\ngenerator = sodtube\neos.gamma = 1.6\n",
                      overrides=["eos.gamma=1.5", "eos.gamma=1.4"])
    assert cfg.component("eos").params.gamma == 1.4


def test_zero_output_interval_means_by_step_only_and_formats_survive_a_dump():
    from flecsph.core.config import dump_config, load_config

    cfg = load_config(text="dimension = 1\ngenerator = sodtube\noutput.h5data_dt = 0\n"
                           "output.formats = h5part, vtk\n")
    assert cfg.output.h5data_dt is None
    assert cfg.output.formats == ["h5part", "vtk"]
    again = load_config(text=dump_config(cfg))
    assert again.output.formats == ["h5part", "vtk"] and again.output.h5data_dt is None


def test_the_resolved_file_shows_gravity_only_for_the_gravity_driver():
    from flecsph.core.config import dump_config, load_config

    hydro = dump_config(load_config(text="dimension = 1\ngenerator = sodtube\n"))
    assert "gravity." not in hydro
    star = dump_config(load_config(text="dimension = 3\ndriver = hydro_gravity\ngenerator = polytrope_star\n"))
    assert "gravity.theta = " in star


def test_flecsphs_viscosity_keys_reach_the_viscosity(tmp_path):
    """sph_viscosity_alpha / beta were listed in a fallback table that never reached
    the component, so a FleCSPH file's viscosity was silently the default."""
    from flecsph.core.config import load_config

    path = tmp_path / "v.par"
    path.write_text("dimension = 1\ngenerator = sodtube\nsph_viscosity_alpha = 0.5\n"
                    "sph_viscosity_beta = 1.0\n")
    visc = load_config(path).component("viscosity")
    assert (visc.name, visc.params.alpha, visc.params.beta) == ("monaghan", 0.5, 1.0)
    path.write_text("dimension = 1\ngenerator = sodtube\nsph_viscosity = 'cullen_dehnen'\n"
                    "sph_viscosity_alpha = 0.05\nsph_viscosity_alpha_max = 1.5\n")
    visc = load_config(path).component("viscosity")
    assert (visc.name, visc.params.alpha_min, visc.params.alpha_max) == ("cullen_dehnen", 0.05, 1.5)


def test_flecsph_numbers_must_be_finite(tmp_path):
    from flecsph.core.config import load_config
    from flecsph.core.errors import ConfigError

    for value in ("nan", "inf", "-" + "9" * 400):
        path = tmp_path / "t.par"
        path.write_text(f"dimension = 1\ngenerator = sodtube\nfinal_iteration = {value}\n")
        with pytest.raises(ConfigError, match=r"t.par:3: final_iteration"):
            load_config(path)
