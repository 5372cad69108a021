"""Measured kicks: the CMU Graphics Lab Motion Capture Database, subject 10, "kick soccer ball".

Acclaim ASF (skeleton) / AMC (motion) files, 120 frames per second, Euler angles in degrees,
kicking leg right. *The data used in this project was obtained from mocap.cs.cmu.edu. The
database was created with funding from NSF EIA-0196217.*

Where the files come from: the folder named by ``KICKLIB_DATA_DIR`` when it is set (tests and
CI point it at a local copy), else a download from mocap.cs.cmu.edu on first use, cached by
pooch in the user's cache folder.

Forward kinematics (Acclaim ASF/AMC specification, as in the CMU viewer): a bone's rotation
relative to its parent is ``L = C M C^-1`` with ``C`` from the bone's ``axis`` (Euler angles,
order XYZ: ``C = Rz Ry Rx``) and ``M`` from the frame's dof values in their listed order; its
direction at rest is the ASF ``direction``. The hip angle is the thigh's relative to the pelvis
(the root), projected onto the pelvis' sagittal (y-z) plane; the knee angle is the angle
between thigh and shank in that plane.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SUBJECT = "10"
TRIALS = ("10_01", "10_02", "10_03", "10_05", "10_06")
BASE_URL = "http://mocap.cs.cmu.edu/subjects/10/"
FRAME_RATE = 120.0
ACKNOWLEDGEMENT = ("The data used in this project was obtained from mocap.cs.cmu.edu. "
                   "The database was created with funding from NSF EIA-0196217.")
CUTOFF_HZ = 12.0   # low-pass cut-off for the angles (see smooth())


class MocapError(ValueError):
    """A motion capture file is missing, malformed or cannot be downloaded."""


# --- ASF ---------------------------------------------------------------------------------

@dataclass
class Bone:
    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray           # degrees
    axis_order: str
    dofs: tuple[str, ...] = ()


@dataclass
class Skeleton:
    bones: dict[str, Bone]
    parents: dict[str, str]
    angle_unit: str = "deg"
    root_order: tuple[str, ...] = ("TX", "TY", "TZ", "RX", "RY", "RZ")
    source: str = ""

    def dof_count(self, bone: str) -> int:
        return len(self.root_order) if bone == "root" else len(self.bones[bone].dofs)


def _rotation(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def euler(angles_deg, order: str) -> np.ndarray:
    """Rotation applying the angles about fixed axes in ``order`` (e.g. "XYZ": X first):
    ``R = R_last ... R_first``."""
    R = np.eye(3)
    for ax, ang in zip(order.lower(), angles_deg):
        R = _rotation(ax, math.radians(ang)) @ R
    return R


def parse_asf(text: str, source: str = "<asf>") -> Skeleton:
    """Parse an Acclaim ASF skeleton. Raises :class:`MocapError` naming the file and line."""
    lines = [ln.split("#")[0].rstrip() for ln in text.splitlines()]
    bones: dict[str, Bone] = {}
    parents: dict[str, str] = {}
    section, current, angle_unit, root_order = None, None, "deg", None
    for number, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line:
            continue
        try:
            if line.startswith(":"):
                section = line.split()[0][1:]
                continue
            words = line.split()
            if section == "units" and words[0] == "angle":
                angle_unit = words[1]
            elif section == "root" and words[0] == "order":
                root_order = tuple(w.upper() for w in words[1:])
            elif section == "bonedata":
                if words[0] == "begin":
                    current = {}
                elif words[0] == "end":
                    if current is None or "name" not in current:
                        raise MocapError("bone without a name")
                    bones[current["name"]] = Bone(
                        name=current["name"], direction=np.array(current["direction"]),
                        length=current["length"], axis=np.array(current["axis"]),
                        axis_order=current["axis_order"], dofs=current.get("dofs", ()))
                    current = None
                elif current is not None:
                    key = words[0]
                    if key == "name":
                        current["name"] = words[1]
                    elif key == "direction":
                        current["direction"] = [float(v) for v in words[1:4]]
                    elif key == "length":
                        current["length"] = float(words[1])
                    elif key == "axis":
                        current["axis"] = [float(v) for v in words[1:4]]
                        current["axis_order"] = words[4]
                    elif key == "dof":
                        current["dofs"] = tuple(words[1:])
            elif section == "hierarchy" and words[0] not in ("begin", "end"):
                for child in words[1:]:
                    parents[child] = words[0]
        except MocapError as err:
            raise MocapError(f"{source}, line {number}: {err}") from None
        except (ValueError, IndexError) as err:
            raise MocapError(f"{source}, line {number}: cannot read {line!r} ({err})") from None
    if current is not None:
        raise MocapError(f"{source}: the file ends inside a bone definition (truncated?)")
    for needed in ("rhipjoint", "rfemur", "rtibia"):
        if needed not in bones:
            raise MocapError(f"{source}: the skeleton has no bone '{needed}'")
        for key in ("direction", "axis"):
            if getattr(bones[needed], key).shape != (3,):
                raise MocapError(f"{source}: bone '{needed}' has a malformed '{key}'")
    if parents.get("rfemur") != "rhipjoint" or parents.get("rtibia") != "rfemur":
        raise MocapError(f"{source}: hierarchy does not chain root-rhipjoint-rfemur-rtibia")
    if angle_unit not in ("deg", "rad"):
        raise MocapError(f"{source}: unknown angle unit {angle_unit!r}")
    return Skeleton(bones, parents, angle_unit, root_order or ("TX", "TY", "TZ", "RX", "RY", "RZ"),
                    source)


# --- AMC ---------------------------------------------------------------------------------

def parse_amc(text: str, skeleton: Skeleton, source: str = "<amc>",
              bones=("rfemur", "rtibia")) -> dict[str, np.ndarray]:
    """Read the dof values of ``bones`` for every frame: ``{bone: (n_frames, n_dof)}``.

    Every frame must be complete and numbered consecutively; a truncated or malformed file
    raises :class:`MocapError` naming the file, the frame and the line."""
    values: dict[str, list] = {b: [] for b in bones}
    seen: set[str] = set()
    frame, expected = None, 1
    lines = text.splitlines()

    def close(frame_number, line_number):
        missing = [b for b in bones if b not in seen]
        if missing:
            raise MocapError(f"{source}: frame {frame_number} (ending at line {line_number}) "
                             f"lacks bones {missing}: the file is truncated or malformed")

    for number, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line.startswith("#") or line.startswith(":"):
            continue
        words = line.split()
        if len(words) == 1 and words[0].isdigit():
            if frame is not None:
                close(frame, number - 1)
            frame = int(words[0])
            if frame != expected:
                raise MocapError(f"{source}, line {number}: frame {frame} follows frame "
                                 f"{expected - 1}; frames must be consecutive")
            expected += 1
            seen = set()
            continue
        if frame is None:
            raise MocapError(f"{source}, line {number}: data before the first frame number")
        name = words[0]
        if name in values:
            n_dof = skeleton.dof_count(name)
            try:
                row = [float(v) for v in words[1:]]
            except ValueError:
                raise MocapError(f"{source}, line {number} (frame {frame}): non-numeric "
                                 f"value for bone '{name}'") from None
            if len(row) != n_dof or not all(math.isfinite(v) for v in row):
                raise MocapError(f"{source}, line {number} (frame {frame}): bone '{name}' "
                                 f"has {len(row)} values, the skeleton gives it {n_dof}")
            values[name].append(row)
            seen.add(name)
    if frame is None:
        raise MocapError(f"{source}: no frames found")
    close(frame, len(lines))
    return {b: np.array(v) for b, v in values.items()}


# --- kinematics --------------------------------------------------------------------------

def _local_rotation(bone: Bone, dof_values, unit: str) -> np.ndarray:
    """``L = C M C^-1`` (Acclaim): C from the bone's axis, M from the dof values."""
    C = euler(bone.axis, bone.axis_order)
    vals = np.degrees(dof_values) if unit == "rad" else np.asarray(dof_values)
    order = "".join(d[1] for d in bone.dofs)         # "rx ry rz" -> "xyz"
    M = euler(vals, order) if bone.dofs else np.eye(3)
    return C @ M @ C.T


def sagittal_angles(skeleton: Skeleton, motion: dict[str, np.ndarray]):
    """Right hip flexion (thigh relative to the pelvis) and knee flexion per frame, rad.

    The pelvis frame of the CMU skeleton has y up, z forward (the feet point along +z) and x
    to the subject's left; both angles are measured in its y-z plane, flexion positive."""
    femur, tibia = skeleton.bones["rfemur"], skeleton.bones["rtibia"]
    hipjoint = _local_rotation(skeleton.bones["rhipjoint"], [], skeleton.angle_unit)
    n = motion["rfemur"].shape[0]
    hip, knee = np.empty(n), np.empty(n)
    for k in range(n):
        R_thigh = hipjoint @ _local_rotation(femur, motion["rfemur"][k], skeleton.angle_unit)
        R_shank = R_thigh @ _local_rotation(tibia, motion["rtibia"][k], skeleton.angle_unit)
        thigh, shank = R_thigh @ femur.direction, R_shank @ tibia.direction
        a_thigh = math.atan2(thigh[2], -thigh[1])
        a_shank = math.atan2(shank[2], -shank[1])
        hip[k] = a_thigh
        knee[k] = a_thigh - a_shank
    return hip, np.unwrap(knee)


def smooth(signal: np.ndarray, fs: float = FRAME_RATE, cutoff: float = CUTOFF_HZ) -> np.ndarray:
    """Zero-lag 4th-order Butterworth low-pass (filtfilt), the usual choice for marker-based
    joint angles (Winter, Biomechanics and Motor Control of Human Movement, ch. 3); 12 Hz keeps
    the kick's content (the fastest knee extension lasts ~0.15 s) and removes marker noise."""
    from scipy.signal import butter, filtfilt

    b, a = butter(4, cutoff / (0.5 * fs))
    return filtfilt(b, a, signal)


# --- files -------------------------------------------------------------------------------

def _file(name: str) -> Path:
    folder = os.environ.get("KICKLIB_DATA_DIR")
    if folder:
        path = Path(folder) / name
        if not path.is_file():
            raise MocapError(f"{name} not found in KICKLIB_DATA_DIR={folder}; put the CMU "
                             f"subject 10 files there or unset KICKLIB_DATA_DIR to download "
                             f"them from {BASE_URL}")
        return path
    try:
        import pooch

        return Path(pooch.retrieve(BASE_URL + name, known_hash=None, fname=name,
                                   path=pooch.os_cache("kicklib") / "cmu_subject10",
                                   progressbar=False))
    except Exception as err:                          # network failures of every kind
        raise MocapError(f"could not download {BASE_URL + name}: {err}. Without internet, "
                         f"set KICKLIB_DATA_DIR to a folder holding {name}") from err


def _read(path: Path) -> str:
    try:
        return path.read_text(errors="strict")
    except (OSError, UnicodeDecodeError) as err:
        raise MocapError(f"cannot read {path}: {err}") from err


def load_skeleton() -> Skeleton:
    path = _file(f"{SUBJECT}.asf")
    return parse_asf(_read(path), str(path))


# --- the kick ----------------------------------------------------------------------------

@dataclass
class MeasuredMotion:
    """A measured kick: time from the window's start ``t`` (s), smoothed ``hip`` and ``knee``
    flexion (rad), the ``window`` (start, end) in trial time (s), and the whole trial."""

    trial: str
    t: np.ndarray
    hip: np.ndarray
    knee: np.ndarray
    window: tuple[float, float]
    frame_rate: float
    trial_t: np.ndarray = field(repr=False)
    trial_hip: np.ndarray = field(repr=False)
    trial_knee: np.ndarray = field(repr=False)
    raw_hip: np.ndarray = field(repr=False)
    raw_knee: np.ndarray = field(repr=False)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def angles(self, t) -> np.ndarray:
        """Hip and knee angles at times ``t`` (from the window's start), by cubic spline
        (2, len(t))."""
        from scipy.interpolate import CubicSpline

        t = np.asarray(t, dtype=float)
        t_trial = self.window[0] + t
        return np.array([CubicSpline(self.trial_t, self.trial_hip)(t_trial),
                         CubicSpline(self.trial_t, self.trial_knee)(t_trial)])

    def velocities(self, t) -> np.ndarray:
        from scipy.interpolate import CubicSpline

        t_trial = self.window[0] + np.asarray(t, dtype=float)
        return np.array([CubicSpline(self.trial_t, self.trial_hip)(t_trial, 1),
                         CubicSpline(self.trial_t, self.trial_knee)(t_trial, 1)])


def kick_window(t: np.ndarray, knee: np.ndarray) -> tuple[int, int]:
    """Frames (start, end) of the kick: from the maximal knee flexion before the fastest knee
    extension to the first minimum of knee flexion after it (the knee fully extended)."""
    velocity = np.gradient(knee, t)
    fastest = int(np.argmin(velocity))
    start = fastest
    while start > 0 and knee[start - 1] >= knee[start]:
        start -= 1
    end = fastest
    while end < len(knee) - 1 and knee[end + 1] <= knee[end]:
        end += 1
    return start, end


def load_cmu_kick(trial: str = "10_06", cutoff: float = CUTOFF_HZ) -> MeasuredMotion:
    """The kick of a CMU subject 10 trial as sagittal hip and knee flexion angles (rad)."""
    if trial not in TRIALS:
        raise ValueError(f"unknown trial {trial!r}; the kick trials of subject 10 are "
                         f"{TRIALS} (10_04 is a walk)")
    skeleton = load_skeleton()
    path = _file(f"{trial}.amc")
    motion = parse_amc(_read(path), skeleton, str(path))
    raw_hip, raw_knee = sagittal_angles(skeleton, motion)
    t = np.arange(raw_hip.size) / FRAME_RATE
    hip, knee = smooth(raw_hip, cutoff=cutoff), smooth(raw_knee, cutoff=cutoff)
    start, end = kick_window(t, knee)
    if end - start < 5:
        raise MocapError(f"{path}: no kick found (window of {end - start} frames)")
    window = slice(start, end + 1)
    return MeasuredMotion(trial=trial, t=t[window] - t[start], hip=hip[window],
                          knee=knee[window], window=(float(t[start]), float(t[end])),
                          frame_rate=FRAME_RATE, trial_t=t, trial_hip=hip, trial_knee=knee,
                          raw_hip=raw_hip, raw_knee=raw_knee)


def motion_from_samples(t, hip, knee, name: str = "synthetic", smoothing: bool = True,
                        cutoff: float = CUTOFF_HZ) -> MeasuredMotion:
    """A :class:`MeasuredMotion` from sampled angles (rad) on a uniform time grid, e.g. a
    simulated motion with added noise; smoothed like the CMU data unless told otherwise.
    The whole sample is the window."""
    t, hip, knee = (np.asarray(v, dtype=float).ravel() for v in (t, hip, knee))
    if not (t.size == hip.size == knee.size) or t.size < 16:
        raise ValueError("t, hip and knee need the same length (at least 16 samples)")
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-9 * t[-1] + 1e-12:
        raise ValueError("motion_from_samples needs a uniform, increasing time grid")
    fs = 1.0 / dt[0]
    sh, sk = (smooth(hip, fs, cutoff), smooth(knee, fs, cutoff)) if smoothing else (hip, knee)
    t0 = t - t[0]
    return MeasuredMotion(trial=name, t=t0, hip=sh, knee=sk, window=(0.0, float(t0[-1])),
                          frame_rate=fs, trial_t=t0, trial_hip=sh, trial_knee=sk,
                          raw_hip=hip, raw_knee=knee)
