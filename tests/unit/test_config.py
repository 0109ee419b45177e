"""Parameter files: parsing, validation errors, overrides and the FleCSPH dialect."""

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


def test_flecsph_file_validates_to_the_same_config_as_native(write):
    native = load_config(write(NATIVE_SOD, "native.par"))
    flecsph = load_config(write(FLECSPH_SOD, "flecsph.par"),
                          ["dimension=1", "generator=sodtube"])
    assert flecsph == native
    assert native.kernel.kind == "wendland_c2"
    assert native.eos.gamma == 1.4
    assert native.generator.lattice_nx == 400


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


def test_flecsph_unsupported_keys_are_reported_by_name(write):
    text = "dimension = 2\nsph_kernel = 'cubic spline'\nairfoil_size = 2.0\n"
    with pytest.raises(ConfigError, match=r"run\.par:3: airfoil_size = '2\.0': unknown key 'airfoil_size'"):
        load_config(write(text))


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
