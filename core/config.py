"""Parameter files: parsing, the FleCSPH dialect, and the validated ``RunConfig``.

Format (as in FleCSPH)::

    # comment
    dimension = 1
    generator = sodtube
    generator.sodtest_num = 1
    kernel = wendland_c4           # a kind selects a component of a slot
    eos = ideal
    eos.gamma = 1.4                # options are namespaced by the slot
    time.final_time = 0.2          # core sections: time, output, sph, tree, boundary

Values may be quoted (``'...'`` or ``"..."``); booleans are yes/no/true/false.
``--set key=value`` overrides a key from the command line.  FleCSPH's own
parameter files (``sph_kernel = "wendland c4"``, ``poly_gamma = 1.4``, ...)
are read too: :data:`FLECSPH_KEYS` maps each of its keys onto this schema.

The pydantic model :class:`RunConfig` is built at run time from the registry,
one discriminated union per slot, so that third-party kinds validate exactly
like built-in ones.  Every error names the file, the line, the key and the
value, and suggests the nearest valid key or kind.
"""

from __future__ import annotations

import functools
import re
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import (BaseModel, ConfigDict, Field, ValidationError, create_model, field_validator,
                      model_validator)

from flecsph.core.errors import ConfigError, UnknownComponentError
from flecsph.core.registry import Registry, get_registry, suggest

__all__ = [
    "ParamEntry",
    "RunConfig",
    "parse_file",
    "parse_text",
    "parse_overrides",
    "load_config",
    "validate_entries",
    "run_config_model",
    "dump_config",
    "FLECSPH_KEYS",
    "ConfigWarning",
]


class ConfigWarning(UserWarning):
    """A parameter was accepted but something about it deserves attention."""


# ---------------------------------------------------------------------------
# parsing


@dataclass(frozen=True)
class ParamEntry:
    """One ``key = value`` line, with where it came from."""

    key: str
    value: str
    file: str
    line: int
    #: the key as written, when the FleCSPH dialect translated it
    written: str | None = None

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}" if self.line else self.file

    def describe(self) -> str:
        key = self.written or self.key
        return f"{self.where}: {key} = {self.value!r}"


_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


def _strip_comment(text: str) -> str:
    """Remove a ``#`` comment that is not inside quotes."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#":
            return text[:i]
    return text


def _unquote(value: str, where: str, key: str) -> str:
    value = value.strip()
    if value[:1] in ("'", '"'):
        if len(value) < 2 or value[-1] != value[0]:
            raise ConfigError(f"{where}: {key}: unterminated quoted value {value!r}")
        return value[1:-1]
    return value


#: a parameter file larger than this is refused before it is read (the largest
#: example is 2 KiB; FleCSPH's files are a few KiB)
MAX_PARAMETER_FILE_BYTES = 16 * 2**20


def _check_value_characters(value: str, where: str, key: str) -> None:
    """A value with a control character or a line separator is never valid: refuse it here,
    with its line, whatever the key (a kind, a number, a file name)."""
    from flecsph.core.component import _bad_character

    ch = _bad_character(value)
    if ch is not None:
        raise ConfigError(f"{where}: {key} = {value!r}: the value holds the control character {ch!r}")


def parse_text(text: str, file: str = "<text>") -> list[ParamEntry]:
    """Parse parameter-file text into entries (no validation of keys yet).

    Lines end at ``\\n`` only (``\\r\\n`` too), as FleCSPH reads them: a form feed,
    vertical tab or Unicode line separator (U+2028, U+0085, ...) inside a comment is
    part of the comment (``str.splitlines`` would break the line there).  A UTF-8 byte
    order mark at the start is ignored.
    """
    entries: list[ParamEntry] = []
    seen: dict[str, ParamEntry] = {}
    if text.startswith("\ufeff"):
        text = text[1:]
    for lineno, raw in enumerate(text.split("\n"), start=1):
        if raw.endswith("\r"):
            raw = raw[:-1]
        line = _strip_comment(raw).strip()
        if not line:
            continue
        where = f"{file}:{lineno}"
        if "=" not in line:
            raise ConfigError(f"{where}: expected 'key = value', got {raw.strip()!r} (no '=')")
        key, value = line.split("=", 1)
        key = key.strip()
        if not _KEY_RE.fullmatch(key):
            raise ConfigError(f"{where}: {key!r} is not a valid key (letters, digits, _ and .)")
        value = _unquote(value, where, key)
        if value == "":
            raise ConfigError(f"{where}: {key} has no value")
        _check_value_characters(value, where, key)
        entry = ParamEntry(key, value, file, lineno)
        if key in seen:
            if key in FLECSPH_KEYS:
                # FleCSPH takes the last value of a repeated key; its own files rely on it.
                warnings.warn(
                    f"{where}: {key} repeats {seen[key].where}; the last value wins, as in FleCSPH",
                    ConfigWarning,
                    stacklevel=2,
                )
                entries = [e for e in entries if e.key != key]
            else:
                raise ConfigError(
                    f"{where}: duplicate key {key!r} (first set at {seen[key].where})"
                )
        seen[key] = entry
        entries.append(entry)
    return entries


def parse_file(path) -> list[ParamEntry]:
    """Read and parse a parameter file; an unreadable file is a ConfigError.

    Only a regular file of at most :data:`MAX_PARAMETER_FILE_BYTES` is read (a FIFO
    would block, ``/dev/zero`` would never end); bytes that are not UTF-8 are an error
    naming their line.
    """
    import os
    import stat

    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such parameter file") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name
        raise ConfigError(f"{path}: cannot read parameter file: {getattr(exc, 'strerror', None) or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"{path}: is a directory, not a parameter file")
    if not stat.S_ISREG(st.st_mode):
        what = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a character device" if stat.S_ISCHR(st.st_mode)
                else "a block device" if stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "not a regular file")
        raise ConfigError(f"{path}: is {what}, not a regular file: a parameter file must be a regular file")
    limit = MAX_PARAMETER_FILE_BYTES
    if st.st_size > limit:
        raise ConfigError(f"{path}: {st.st_size} bytes; a parameter file has at most {limit // 2**20} MiB")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read parameter file: {exc.strerror or exc}") from None
    if len(data) > limit:  # it grew since the stat
        raise ConfigError(f"{path}: more than {limit // 2**20} MiB; a parameter file has at most that")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ConfigError(f"{path}:{line}: not UTF-8 text: byte 0x{data[exc.start]:02x} at column "
                          f"{column} ({exc.reason})") from None
    return parse_text(text, str(path))


def parse_overrides(overrides) -> list[ParamEntry]:
    """``--set key=value`` strings into entries (file ``--set``)."""
    entries = []
    for i, item in enumerate(overrides or (), start=1):
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected key=value")
        key, value = item.split("=", 1)
        key = key.strip()
        if not _KEY_RE.fullmatch(key):
            raise ConfigError(f"--set {item!r}: {key!r} is not a valid key")
        value = _unquote(value, "--set", key)
        _check_value_characters(value, "--set", key)
        entries.append(ParamEntry(key, value, "--set", 0))
    return entries


def merge(base: list[ParamEntry], overrides: list[ParamEntry]) -> list[ParamEntry]:
    """Overrides replace entries of the same key (after FleCSPH translation)."""
    keys = {e.key for e in overrides}
    return [e for e in base if e.key not in keys] + list(overrides)


# ---------------------------------------------------------------------------
# the FleCSPH dialect


def _kind_name(value: str) -> str:
    """FleCSPH maps names case-insensitively, with spaces as underscores."""
    return re.sub(r"[\s\-]+", "_", value.strip().lower())


_FLECSPH_EOS = {"ideal_fluid": "ideal", "ideal": "ideal", "polytropic": "polytrope",
                "polytrope": "polytrope", "white_dwarf": "white_dwarf"}
_FLECSPH_VISCOSITY = {"artificial_viscosity": "monaghan", "none": "none"}


def _flecsph_kernel(value: str) -> list[tuple[str, str]]:
    kind = _kind_name(value)
    return [("kernel", "sinc" if kind in ("sinc", "sinc_ker") else kind)]


def _bool(value: str) -> bool:
    # FleCSPH: "yes" or "true" is true, anything else false; a word that is
    # neither a yes nor a no is more likely a typo than a "no"
    word = value.strip().strip("\"'").lower()
    if word not in ("yes", "true", "no", "false"):
        raise ValueError(f"{value!r} is not yes/no (true/false)")
    return word in ("yes", "true")


def _flecsph_thermokinetic(value: str) -> list[tuple[str, str]]:
    return [("formulation", "thermokinetic" if _bool(value) else "standard")]


_FLECSPH_FORCES = {"gravity": "uniform_gravity", "walls": "walls", "spherical_wall": "spherical_wall",
                   "sphere_wall": "spherical_wall"}


def _flecsph_forces(value: str) -> list[tuple[str, str]]:
    """``"walls:y,gravity"`` -> ``force = walls, uniform_gravity`` and ``force.walls.axes = y``."""
    kinds, out = [], []
    for item in value.split(","):
        name, _, arg = item.strip().partition(":")
        name = _kind_name(name)
        if not name or name == "none":
            continue
        kind = _FLECSPH_FORCES.get(name, name)
        kinds.append(kind)
        if arg:
            out.append((f"force.{kind}.axes", arg.strip()))
    return [("force", ", ".join(kinds) or "none")] + out


def _rename(native: str, mapping: dict | None = None):
    def translate(value: str) -> list[tuple[str, str]]:
        if mapping is not None:
            kind = _kind_name(value)
            return [(native, mapping.get(kind, kind))]
        return [(native, value)]

    return translate


#: FleCSPH key -> function(value) -> [(native key, value), ...].  Generator
#: options keep FleCSPH's names (``generator.lattice_nx``), so a generator
#: documents them once.  Keys absent from this table are reported by name.
FLECSPH_KEYS: dict[str, Any] = {
    # time stepping
    "initial_iteration": _rename("time.initial_iteration"),
    "final_iteration": _rename("time.final_iteration"),
    "initial_time": _rename("time.initial_time"),
    "final_time": _rename("time.final_time"),
    "initial_dt": _rename("time.initial_dt"),
    "timestep_cfl_factor": _rename("time.cfl_factor"),
    "adaptive_timestep": _rename("time.adaptive"),
    # SPH
    "sph_kernel": _flecsph_kernel,
    "sph_sinc_index": _rename("kernel.n"),
    "sph_eta": _rename("sph.eta"),
    "sph_smoothing_length": _rename("sph.smoothing_length"),
    "sph_variable_h": _rename("sph.variable_h"),
    "sph_viscosity": _rename("viscosity", _FLECSPH_VISCOSITY),
    "sph_viscosity_alpha": _rename("viscosity.alpha"),
    "sph_viscosity_beta": _rename("viscosity.beta"),
    "sph_viscosity_epsilon": _rename("viscosity.epsilon"),
    "thermokinetic_formulation": _flecsph_thermokinetic,
    # EOS
    "eos_type": _rename("eos", _FLECSPH_EOS),
    "poly_gamma": _rename("eos.gamma"),
    # boundaries and forces
    "periodic_boundary_x": _rename("boundary.periodic_x"),
    "periodic_boundary_y": _rename("boundary.periodic_y"),
    "periodic_boundary_z": _rename("boundary.periodic_z"),
    "external_force_type": _flecsph_forces,
    "gravity_acceleration_constant": _rename("force.uniform_gravity.g"),
    "extforce_wall_powerindex": _rename("force.walls.power_index"),
    "extforce_wall_steepness": _rename("force.walls.steepness"),
    # output
    "output_h5data_prefix": _rename("output.prefix"),
    "initial_data_prefix": _rename("output.initial_data_prefix"),
    "out_screen_every": _rename("output.screen_every"),
    "out_scalar_every": _rename("output.scalar_every"),
    "out_diagnostic_every": _rename("output.diagnostic_every"),
    "out_h5data_every": _rename("output.h5data_every"),
    "out_h5data_separate_iterations": _rename("output.separate_iterations"),
}
#: FleCSPH's initial-data keys: options of the selected generator, same names.
FLECSPH_GENERATOR_KEYS = (
    "nparticles", "lattice_nx", "sodtest_num", "equal_mass", "sph_separation",
    "lattice_type", "domain_type", "box_length", "box_width", "box_height",
    "sphere_radius", "density_profile", "rho_initial", "pressure_initial",
    "uint_initial", "sedov_blast_energy", "sedov_blast_radius",
    "noh_infall_velocity", "lattice_perturbation_amplitude", "flow_velocity",
    "KH_density_ratio", "KH_A", "KH_lambda",
)
for _key in FLECSPH_GENERATOR_KEYS:
    FLECSPH_KEYS[_key] = _rename(f"generator.{_key}")


def translate_flecsph(entries: list[ParamEntry]) -> list[ParamEntry]:
    """Map FleCSPH keys onto native ones; other keys pass through unchanged."""
    out = []
    for e in entries:
        fn = FLECSPH_KEYS.get(e.key)
        if fn is None:
            out.append(e)
            continue
        try:
            translated = fn(e.value)
        except ValueError as exc:
            raise ConfigError(f"{e.where}: {e.written or e.key} = {e.value!r}: {exc}") from None
        for key, value in translated:
            out.append(replace(e, key=key, value=value, written=e.written or e.key))
    # a native key may be given twice through two FleCSPH spellings
    seen: dict[str, ParamEntry] = {}
    for e in out:
        if e.key in seen and seen[e.key].file == e.file:
            raise ConfigError(
                f"{e.where}: {e.written or e.key} sets {e.key}, already set at {seen[e.key].describe()}"
            )
        seen[e.key] = e
    return out


# ---------------------------------------------------------------------------
# the schema


class Section(BaseModel):
    """A core section of the parameter file (``time.``, ``output.``, ...)."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)

    @field_validator("*", mode="after")
    @classmethod
    def _option_value_is_sane(cls, value):
        # finite floats of sane magnitude, int64 integers, no control characters
        from flecsph.core.component import check_option_value

        return check_option_value(value)


#: bounds of the core's dimensional options: a length, time or time step beyond
#: them is a typo (the age of the universe is 4e17 s, a proton 1e-13 cm)
LENGTH_RANGE = (1e-30, 1e30)
TIME_LIMIT = 1e30

#: the longest suffix flecsph appends to output.prefix (``.checkpoint.h5part`` and a
#: temp-file tag), kept free within the 255-byte limit of a file name
PREFIX_SUFFIX_RESERVE = 40
MAX_PATH_BYTES = 1024


def check_output_path(value: str, key: str, *, folder: bool = False) -> str:
    """A safe output path: not empty; no NUL, control characters or line separators;
    each component at most 255 bytes (the prefix's last one 255 - 40, for the suffixes
    appended to it), 1024 bytes in all; as a prefix (``folder=False``) its last
    component names a visible file: not ``.`` or ``..``, no trailing ``/``, not
    starting with ``.`` (``out/.`` would write the hidden ``out/..h5part``).
    Subfolders (``out/sod``) are fine."""
    from flecsph.core.component import _bad_character

    if value == "" or value.strip() == "":
        raise ValueError(f"{key} is empty")
    ch = _bad_character(value)
    if ch is not None:
        raise ValueError(f"{key} = {value!r} holds the control character {ch!r}")
    size = len(value.encode("utf-8", "surrogatepass"))
    if size > MAX_PATH_BYTES:
        raise ValueError(f"{key} is {size} bytes long; at most {MAX_PATH_BYTES}")
    parts = value.split("/")
    for i, part in enumerate(parts):
        n = len(part.encode("utf-8", "surrogatepass"))
        room = 255 if (folder or i < len(parts) - 1) else 255 - PREFIX_SUFFIX_RESERVE
        if n > room:
            raise ValueError(f"{key} = {value[:40]!r}...: a path component of {n} bytes; at most {room}")
    if not folder:
        last = parts[-1]
        if last == "":
            raise ValueError(f"{key} = {value!r} ends with '/': give a file name prefix "
                             f"(e.g. {value.rstrip('/') or 'out'}/run)")
        if last in (".", ".."):
            raise ValueError(f"{key} = {value!r} names a folder, not a file name prefix "
                             f"(e.g. {value}/run)")
        if last.startswith("."):
            raise ValueError(f"{key} = {value!r} would write hidden files ({last}.h5part): "
                             "a prefix's file name must not start with '.'")
    return value


class TimeOptions(Section):
    """Time stepping (consumed by the drivers)."""

    initial_time: float = Field(0.0, ge=-TIME_LIMIT, le=TIME_LIMIT,
                                description="Time of the initial data (|t| <= 1e30).")
    final_time: float = Field(1.0, ge=-TIME_LIMIT, le=TIME_LIMIT,
                              description="Stop when the time reaches this value; hit exactly "
                                          "(not before initial_time; equal: the initial state alone; "
                                          "|t| <= 1e30).")
    initial_iteration: int = Field(0, ge=0, description="Step number of the initial data.")
    final_iteration: Optional[int] = Field(
        None, ge=0, description="Stop after this step (none: stop at final_time only)."
    )

    @model_validator(mode="after")
    def _ends_after_it_starts(self):
        if self.final_time < self.initial_time:  # equal: the initial state alone
            raise ValueError(f"time.final_time = {self.final_time} must not be before "
                             f"time.initial_time = {self.initial_time}")
        if self.final_iteration is not None and self.final_iteration < self.initial_iteration:
            raise ValueError(f"time.final_iteration = {self.final_iteration} must not be before "
                             f"time.initial_iteration = {self.initial_iteration}")
        return self
    initial_dt: float = Field(1e-3, ge=LENGTH_RANGE[0], le=TIME_LIMIT,
                              description="First time step; the fixed step when adaptive = no "
                                          "(1e-30 to 1e30).")
    cfl_factor: float = Field(
        0.3, ge=1e-4, le=2.0,
        description="Courant factor of the adaptive step, in units of the kernel's resolution "
                    "length h / width (FleCSPH timestep_cfl_factor; 1e-4 to 2).",
    )
    adaptive: bool = Field(True, description="Adapt the global step (CFL and acceleration criteria).")


class OutputOptions(Section):
    """Output cadence and file names (H5part snapshots, the scalar log)."""

    h5data_dt: Optional[float] = Field(
        None, ge=LENGTH_RANGE[0], le=TIME_LIMIT,
        description="Also a snapshot every this much time, hit exactly (none: by step only; "
                    "1e-30 to 1e30).",
    )
    prefix: str = Field("output_data", min_length=1,
                        description="Snapshots go to <prefix>.h5part; subfolders are made (out/sod). "
                                    "Not empty, no control characters, no trailing '/', its file name "
                                    "not starting with '.', at most 215 bytes per name, 1024 in all.")
    initial_data_prefix: str = Field(
        "initial_data", min_length=1,
        description="`flecsph generate` writes <initial_data_prefix>.h5part (the rules of prefix).",
    )
    checkpoint_dir: Optional[str] = Field(
        None, min_length=1,
        description="A folder for checkpoints (e.g. on another disk): when set, every checkpoint "
                    "is written there instead of beside the output; none: beside the output.",
    )

    @field_validator("prefix", "initial_data_prefix")
    @classmethod
    def _safe_prefix(cls, value, info):
        return check_output_path(value, f"output.{info.field_name}")

    @field_validator("checkpoint_dir")
    @classmethod
    def _safe_folder(cls, value):
        return None if value is None else check_output_path(value, "output.checkpoint_dir", folder=True)

    h5data_every: int = Field(10, ge=0, description="Snapshot every this many steps (0: never).")
    scalar_every: int = Field(10, ge=0, description="Scalar log every this many steps (0: never).")
    screen_every: int = Field(1, ge=0, description="Progress line every this many steps (0: never).")
    diagnostic_every: int = Field(10, ge=0, description="Diagnostics every this many steps (0: never).")
    separate_iterations: bool = Field(False, description="One H5part file per snapshot.")
    checkpoint_every: int = Field(
        0, ge=0, description="Checkpoint (bitwise restart) every this many steps (0: at the end only)."
    )


class SPHOptions(Section):
    """Smoothing lengths (paper eq. 8)."""

    eta: float = Field(
        1.5, ge=0.05, le=5,
        description="h = eta * kernel width * (m/rho)^(1/D); kernel width = support / (2 sigma) "
                    "(Dehnen & Aly 2012), so one eta means one resolution for every kernel. "
                    "1.5 (FleCSPH's default) keeps the Wendland kernels' density bias near 1e-3; "
                    "the cubic spline is best at 1.2 (0.05 to 5).",
    )
    variable_h: bool = Field(True, description="Adapt h per particle (eq. 8); no: one h for all.")
    smoothing_length: Optional[float] = Field(
        None, ge=LENGTH_RANGE[0], le=LENGTH_RANGE[1],
        description="A constant smoothing length (support radius; 1e-30 to 1e30); none: from eta.",
    )


class TreeOptions(Section):
    """The hashed tree and its traversals."""

    curve: Literal["morton", "hilbert"] = Field("morton", description="Space-filling curve of the keys.")
    bucket_size: int = Field(16, ge=1, le=4096, description="Most particles in a leaf (16 measured best).")
    ncrit: int = Field(64, ge=1, le=65536, description="Most particles in a group of the traversal (64 measured best).")


class BoundaryOptions(Section):
    """Periodic boundaries per axis (minimum image)."""

    periodic_x: bool = Field(False, description="Periodic along x.")
    periodic_y: bool = Field(False, description="Periodic along y.")
    periodic_z: bool = Field(False, description="Periodic along z.")


class GravityOptions(Section):
    """Self-gravity by the fast multipole method (used by driver = hydro_gravity only)."""

    G: float = Field(
        1.0, ge=1e-30, le=1e30,
        description="Gravitational constant in the run's units (6.674e-8 for CGS scenes; 1e-30 to 1e30).",
    )
    theta: float = Field(
        0.5, ge=0, le=1.5,
        description="Opening angle of the multipole acceptance criterion (the paper's tan theta_MAC): "
                    "a cell pair interacts by multipoles when (r_A + r_B) < theta * distance; "
                    "0 gives the exact O(N^2) sum.",
    )
    order: int = Field(
        2, ge=0, le=3,
        description="Multipole expansion order: 0 the paper's eq. 9 (monopole, one field per cell: "
                    "angular momentum conserved to round-off, force error ~ theta^1), 1 monopole with "
                    "its tidal term, 2 quadrupole, 3 octupole (error ~ theta^(order+1)).",
    )
    softening: Literal["none", "kernel"] = Field(
        "kernel",
        description="none: point masses; kernel: the gravity of a particle smoothed by the SPH kernel "
                    "(support radius h), consistent with the hydro kernel.",
    )
    self_gravity: bool = Field(True, description="Compute self-gravity (no: external forces only).")
    gradh_term: bool = Field(
        True,
        description="With kernel softening and adaptive h (grad-h formulations), add the "
                    "gravitational grad-h term (Price & Monaghan 2007) so that energy is conserved.",
    )


class InputOptions(Section):
    """What an input file (initial_data, --restart) may do."""

    allow_external: bool = Field(
        False,
        description="Follow HDF5 external links and external raw storage in initial_data and "
                    "--restart files (no: such a file is refused; it could copy another file's "
                    "bytes into the outputs).",
    )


SECTIONS: dict[str, type[Section]] = {
    "time": TimeOptions,
    "output": OutputOptions,
    "input": InputOptions,
    "sph": SPHOptions,
    "tree": TreeOptions,
    "boundary": BoundaryOptions,
    "gravity": GravityOptions,
}

#: slots that select any number of kinds (``force = walls, uniform_gravity``);
#: their options are namespaced by kind: ``force.walls.power_index = 5``.
MULTI_SLOTS = ("force",)

#: the default kind of each slot that has one; a slot with no default is optional.
DEFAULT_KINDS = {"kernel": "wendland_c4", "eos": "ideal", "viscosity": "monaghan",
                 "formulation": "standard", "driver": "hydro"}


class RunConfigBase(BaseModel):
    """Base of the generated :class:`RunConfig`."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)

    dimension: int = Field(ge=1, le=3, description="Number of spatial dimensions (1, 2 or 3).")
    initial_data: Optional[str] = Field(
        None, min_length=1,
        description="An H5part file to start from (its last step) instead of a generator.",
    )

    @field_validator("initial_data")
    @classmethod
    def _plain_file_name(cls, value):
        from flecsph.core.component import check_option_value

        return check_option_value(value)

    @model_validator(mode="after")
    def _particles_fit(self):
        """Refuse a generator's particle count beyond MAX_PARTICLES or this machine's
        memory before anything is allocated (``check`` and ``run`` alike)."""
        from flecsph.core.particles import MAX_PARTICLES, machine_memory, run_memory

        gen = self.component("generator") if getattr(self, "generator", None) is not None else None
        if gen is None or self.initial_data is not None:
            return self
        try:
            n = gen.estimate_particles(self)
        except Exception:  # noqa: BLE001 - an estimate never stops validation; generate() decides
            n = None
        if n is None:
            return self
        need = run_memory(n, self.dimension)
        have = machine_memory()
        if n <= MAX_PARTICLES and (have is None or need <= have):
            return self
        names = _size_options_set(gen, self.generator)
        what = ", ".join(f"generator.{k} = {_format(getattr(gen.params, k))}" for k in names)
        what = what or f"generator {gen.name}"
        if n > MAX_PARTICLES:
            raise ValueError(f"{what}: about {n:.2g} particles, more than the {MAX_PARTICLES:.3g} "
                             f"(2^31) a run can hold")
        raise ValueError(f"{what}: about {n:.2g} particles, ~{_gib(need)} GiB, more than this "
                         f"machine's {_gib(have)} GiB")

    @model_validator(mode="after")
    def _dimensions_supported(self):
        reg = get_registry()
        for slot in reg.slots():
            sels = getattr(self, slot, None)
            if sels is None:
                continue
            for sel in sels if slot in MULTI_SLOTS else (sels,):
                cls = reg.get(slot, sel.kind)
                if self.dimension not in cls.dimensions:
                    raise ValueError(
                        f"{slot} {sel.kind!r} supports dimensions {cls.dimensions}, "
                        f"not dimension = {self.dimension}"
                    )
        return self

    @model_validator(mode="after")
    def _components_accept_the_run(self):
        for slot in get_registry().slots():
            for comp in self.components(slot):
                try:
                    comp.check_config(self)
                except ValueError as exc:
                    text = str(exc)
                    raise ValueError(text if text.startswith(f"{slot} ") else f"{slot} {comp.name}: {text}") from None
        return self

    def component(self, slot: str):
        """An instance of the component selected for ``slot`` (or None).

        For a multi-valued slot (``force``) use :meth:`components`.
        """
        if slot in MULTI_SLOTS:
            raise TypeError(f"{slot} selects several kinds: use components({slot!r})")
        sel = getattr(self, slot, None)
        if sel is None:
            return None
        cls = get_registry().get(slot, sel.kind)
        return cls(cls.Params(**sel.model_dump(exclude={"kind"})))

    def components(self, slot: str) -> list:
        """Instances of every component selected for ``slot``."""
        if slot not in MULTI_SLOTS:
            one = self.component(slot)
            return [] if one is None else [one]
        reg = get_registry()
        out = []
        for sel in getattr(self, slot, ()) or ():
            cls = reg.get(slot, sel.kind)
            out.append(cls(cls.Params(**sel.model_dump(exclude={"kind"}))))
        return out


def _gib(nbytes: float) -> str:
    g = nbytes / 2**30
    return f"{g:.3g}" if g < 1000 else f"{g:.0f}"


def _size_options_set(gen, selection) -> list[str]:
    """The generator's size options that were set, the furthest from its default first."""
    import math

    fields = type(gen.params).model_fields
    chosen = []
    for name in getattr(gen, "size_options", ()):
        if name not in selection.model_fields_set or name not in fields:
            continue
        value, default = getattr(gen.params, name), fields[name].default
        try:
            ratio = abs(math.log(abs(float(value)) / abs(float(default))))
        except (TypeError, ValueError, ZeroDivisionError, ArithmeticError):
            ratio = 0.0
        chosen.append((ratio, name))
    return [name for _, name in sorted(chosen, key=lambda t: -t[0])]


def _selection_model(slot: str, kind: str, cls) -> type[BaseModel]:
    """``{kind: Literal[kind], **cls.Params fields}`` as a pydantic model."""
    return create_model(
        f"{slot}_{kind}",
        __base__=cls.Params,
        __doc__=cls.summary,
        kind=(Literal[kind], Field(kind, description=f"the {slot} kind")),
    )


@functools.lru_cache(maxsize=8)
def run_config_model(registry: Registry | None = None) -> type[RunConfigBase]:
    """The pydantic RunConfig for the installed components."""
    reg = registry or get_registry()
    fields: dict[str, Any] = {}
    for slot in reg.slots():
        kinds = reg.kinds(slot)
        if not kinds:
            continue
        models = [_selection_model(slot, k, reg.get(slot, k)) for k in kinds]
        union = models[0] if len(models) == 1 else Annotated[Union[tuple(models)], Field(discriminator="kind")]
        default = DEFAULT_KINDS.get(slot)
        if slot in MULTI_SLOTS:
            fields[slot] = (tuple[union, ...], Field((), description=f"the {slot}s (any number)"))
        elif default in kinds:
            model = models[kinds.index(default)]
            fields[slot] = (union, Field(default_factory=model, description=f"the {slot}"))
        else:
            fields[slot] = (Optional[union], Field(None, description=f"the {slot} (none if unset)"))
    for name, section in SECTIONS.items():
        fields[name] = (section, Field(default_factory=section, description=section.__doc__))
    return create_model("RunConfig", __base__=RunConfigBase, **fields)


def __getattr__(name):
    if name == "RunConfig":
        return run_config_model()
    raise AttributeError(name)


# ---------------------------------------------------------------------------
# validation


_NUMBER_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _coerce(value: str, info):
    """Help pydantic where a parameter-file string cannot be read as is.

    ``Literal[0, 1]`` options need the int, ``int`` options accept ``1e5``,
    and ``none`` clears an optional option.  Everything else is left to
    pydantic's lax mode (``"1.4"`` -> 1.4, ``"yes"`` -> True).
    """
    import typing

    ann = info.annotation
    args = typing.get_args(ann)
    optional = type(None) in args
    if optional and value.strip().lower() == "none":
        return None
    inner = [a for a in args if a is not type(None)] if optional else [ann]
    target = inner[0] if len(inner) == 1 else None
    if typing.get_origin(target) is typing.Literal:
        lits = typing.get_args(target)
        if all(isinstance(v, int) and not isinstance(v, bool) for v in lits):
            try:
                return int(value)
            except ValueError:
                return value
    if target is int and _NUMBER_RE.match(value.strip()):
        number = float(value)
        if number.is_integer() and abs(number) < 2**63:
            return int(number)
    return value


def _nest(entries: list[ParamEntry], reg: Registry) -> tuple[dict, dict[str, ParamEntry]]:
    """Entries to the nested dict pydantic validates; check keys and kinds first."""
    slots = set(reg.slots())
    top = {"dimension", "initial_data"} | set(SECTIONS) | {s for s in slots if reg.kinds(s)}
    data: dict[str, Any] = {}
    by_key: dict[str, ParamEntry] = {}
    # kinds first, so options can be checked against the selected kind
    for e in entries:
        by_key[e.key] = e
    for e in entries:
        head, _, rest = e.key.partition(".")
        if head not in top:
            valid = sorted(top) + sorted(FLECSPH_KEYS)
            hint = suggest(e.key, valid)
            if head in slots:
                raise ConfigError(f"{e.describe()}: no {head} kinds are installed")
            raise ConfigError(f"{e.describe()}: unknown key {e.written or e.key!r}{hint}")
        if head in MULTI_SLOTS and not rest:
            kinds = [_kind_name(k) for k in e.value.split(",") if k.strip()]
            kinds = [k for k in kinds if k != "none"]
            if len(set(kinds)) != len(kinds):
                raise ConfigError(f"{e.describe()}: a {head} kind is selected twice")
            for kind in kinds:
                try:
                    reg.entry(head, kind)
                except UnknownComponentError as exc:
                    raise ConfigError(f"{e.describe()}: {exc}") from None
            data[head] = {k: {"kind": k} for k in kinds}
        elif head in slots and not rest:
            kind = _kind_name(e.value)
            try:
                reg.entry(head, kind)
            except UnknownComponentError as exc:
                raise ConfigError(f"{e.describe()}: {exc}") from None
            data.setdefault(head, {})["kind"] = kind
    for e in entries:
        head, _, rest = e.key.partition(".")
        if head in ("dimension", "initial_data"):
            if rest:
                raise ConfigError(f"{e.describe()}: unknown key {e.key!r} (did you mean {head!r}?)")
            data[head] = e.value
        elif head in SECTIONS:
            section = SECTIONS[head]
            if not rest:
                raise ConfigError(f"{e.describe()}: {head} is a section; set {head}.<option>")
            if rest not in section.model_fields:
                hint = suggest(rest, section.model_fields)
                hint = hint.replace("'", f"'{head}.", 1) if hint else ""
                raise ConfigError(
                    f"{e.describe()}: unknown key {e.written or e.key!r}{hint}; {head} options: "
                    + ", ".join(section.model_fields)
                )
            data.setdefault(head, {})[rest] = _coerce(e.value, section.model_fields[rest])
        elif rest and head in MULTI_SLOTS:
            kind, _, opt = rest.partition(".")
            chosen = data.get(head, {})
            if kind not in chosen:
                listed = ", ".join(chosen) or "none"
                raise ConfigError(
                    f"{e.describe()}: {head} {kind!r} is not selected (set '{head} = {kind}'; "
                    f"selected: {listed})"
                )
            params = reg.get(head, kind).Params.model_fields
            if not opt or opt not in params:
                hint = suggest(opt, params)
                hint = hint.replace("'", f"'{head}.{kind}.", 1) if hint else ""
                raise ConfigError(
                    f"{e.describe()}: {head} {kind!r} has no option {opt!r}{hint}; its options: "
                    + (", ".join(params) or "none")
                )
            chosen[kind][opt] = _coerce(e.value, params[opt])
        elif rest:  # slot option
            sel = data.get(head, {}).get("kind", DEFAULT_KINDS.get(head))
            if sel is None:
                raise ConfigError(f"{e.describe()}: set '{head} = <kind>' to select a {head} before giving its options")
            params = reg.get(head, sel).Params.model_fields
            if rest not in params:
                if e.written and e.written in FLECSPH_GENERATOR_KEYS + ("poly_gamma", "sph_sinc_index"):
                    # FleCSPH passes every key to every program; a key the selected
                    # component does not use is reported, not silently dropped.
                    warnings.warn(
                        f"{e.describe()}: FleCSPH key {e.written} is not used by {head} {sel!r}; ignored",
                        ConfigWarning,
                        stacklevel=3,
                    )
                    continue
                hint = suggest(rest, params)
                hint = hint.replace("'", f"'{head}.", 1) if hint else ""
                opts = ", ".join(params) or "none"
                raise ConfigError(
                    f"{e.describe()}: {head} {sel!r} has no option {rest!r}{hint}; its options: {opts}"
                )
            data.setdefault(head, {"kind": sel})[rest] = _coerce(e.value, params[rest])
    return data, by_key


def _entry_for(loc: tuple, by_key: dict[str, ParamEntry], reg: Registry) -> tuple[str, ParamEntry | None]:
    parts = [str(p) for p in loc]
    if parts and parts[0] in MULTI_SLOTS and len(parts) > 1 and parts[1].isdigit():
        parts.pop(1)  # the list index; the tag that follows names the kind
        if len(parts) > 1 and parts[1] in reg.kinds(parts[0]):
            key = ".".join(parts)
            return key, by_key.get(key) or by_key.get(parts[0])
    if parts and parts[0] in reg.slots() and len(parts) > 1 and parts[1] in reg.kinds(parts[0]):
        parts.pop(1)  # the discriminator tag
    key = ".".join(parts)
    entry = by_key.get(key)
    if entry is None and parts:
        entry = by_key.get(parts[0])  # a kind whose default options fail
    return key, entry


def validate_entries(entries: list[ParamEntry], registry: Registry | None = None):
    """Validate parsed (and translated) entries into a RunConfig."""
    reg = registry or get_registry()
    data, by_key = _nest(entries, reg)
    for slot in MULTI_SLOTS:
        if slot in data:
            data[slot] = list(data[slot].values())
    model = run_config_model(registry)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            key, entry = _entry_for(err["loc"], by_key, reg)
            msg = err["msg"]
            if msg.startswith("Value error, "):
                msg = msg[len("Value error, "):]
            if entry is None or "." not in key:
                # a check across keys (a model validator): locate the first key it names
                words = re.findall(r"\b([a-z_]+\.[a-z_.]*[a-z_])\b", msg)
                words += re.findall(r"\b([a-z_]+) = ", msg)  # "dimension = 1"
                for named in words:
                    if named in by_key:
                        key, entry = named, by_key[named]
                        break
            msg = " ".join(msg.split("\n"))  # one problem, one line
            if err["type"] == "missing":
                lines.append(f"missing key {key!r}: {msg.lower()}")
            elif entry is not None:
                # a cross-key message that starts with the key needs it once only
                named = msg.startswith(f"{key} ") or msg.startswith(f"{key}:")
                lines.append(f"{entry.describe()}: {msg}" if named else f"{entry.describe()}: {key}: {msg}")
            else:
                lines.append(f"{key or 'configuration'}: {msg}")
        raise ConfigError("\n".join(dict.fromkeys(lines))) from None


def load_config(path=None, overrides=(), text: str | None = None, registry: Registry | None = None):
    """Parse, translate and validate a parameter file (plus ``--set`` overrides)."""
    if text is not None:
        entries = parse_text(text, str(path or "<text>"))
    elif path is not None:
        entries = parse_file(path)
    else:
        entries = []
    entries = translate_flecsph(entries)
    entries = merge(entries, translate_flecsph(parse_overrides(overrides)))
    cfg = validate_entries(entries, registry)
    if text is None and cfg.initial_data is not None:
        # a user's file (not a stored configuration re-read elsewhere, which need
        # not find its initial data): the file must exist, named with its line
        entry = next((e for e in entries if e.key == "initial_data"), None)
        where = f"{entry.where}: " if entry is not None else ""
        try:
            found = Path(cfg.initial_data).is_file()
        except (OSError, ValueError):
            found = False
        if not found:
            raise ConfigError(f"{where}initial_data = {cfg.initial_data}: no such file")
    return cfg


def _format(value) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value if re.fullmatch(r"[A-Za-z0-9_.+\-/]+", value) else repr(value)
    return repr(value)


def dump_config(cfg) -> str:
    """The resolved configuration as a native parameter file (every key explicit)."""
    out = [f"dimension = {cfg.dimension}"]
    if cfg.initial_data is not None:
        out.append(f"initial_data = {_format(cfg.initial_data)}")
    reg = get_registry()
    for slot in reg.slots():
        sel = getattr(cfg, slot, None)
        if sel is None:
            continue
        if slot in MULTI_SLOTS:
            if sel:
                out.append(f"{slot} = " + ", ".join(s.kind for s in sel))
            for one in sel:
                for k, v in one.model_dump(exclude={"kind"}).items():
                    if v is not None:
                        out.append(f"{slot}.{one.kind}.{k} = {_format(v)}")
            continue
        out.append(f"{slot} = {sel.kind}")
        for k, v in sel.model_dump(exclude={"kind"}).items():
            if v is not None:
                out.append(f"{slot}.{k} = {_format(v)}")
    for name in SECTIONS:
        for k, v in getattr(cfg, name).model_dump().items():
            if v is not None:
                out.append(f"{name}.{k} = {_format(v)}")
    return "\n".join(out) + "\n"
