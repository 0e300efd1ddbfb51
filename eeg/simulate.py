"""Simulated observers: a generative model of the EEG of a person watching an agent play.

Development and CI have no EEG rig, so a :class:`SimulatedSubject` stands in for the human.
It is a generative model of scalp EEG; labels for anything downstream must come from
*decoding* its EEG (:mod:`eeg.decoding`), never from the model's hidden state.

The model
---------
Continuous signal (volts) on the montage's electrodes (:mod:`eeg.montages`) =

- **background**: 1/f^beta activity with RMS ``background_uv`` in 0.5-40 Hz, spatially
  correlated between electrodes as ``(1 - r) exp(-distance / spatial_length_m) + r`` with
  ``r = reference_share`` (the common reference's own activity);
- **posterior alpha**: two narrow-band (SD 0.8 Hz) sources at O1 and O2 at the individual
  alpha frequency, waxing and waning as band-limited noise does;
- **eye blinks**: a Poisson process (``blink_per_min``), each a 0.35 s positive deflection
  of ``blink_uv`` at Fpz decaying with distance from the eyes (Gaussian, SD 4.5 cm);
- **mains** at 50 or 60 Hz with a per-channel amplitude, **slow drift** (Lorentzian, corner
  0.05 Hz), white **amplifier noise**, and with probability ``p_bad_channel`` per session one
  **bad channel** (extra noise and mains pickup);
- **session-to-session changes** (:class:`SessionEffects`): cap placement, channel gains,
  background level, ErrP latency and amplitude differ between two recordings of a subject
  (each game is its own session, as in the paper's protocol);
- **evoked activity on every displayed action**: an occipital visual response (P1/N1/P2,
  100/170/250 ms) scaled by the game and by whether the agent moved, and a centro-parietal
  positivity (about 350 ms at Pz) to every evaluated action;
- **the ErrP**, on actions the observer *perceives* as wrong: a fronto-central negativity
  (about 250 ms, centred near FCz), a central positivity (about 330-460 ms, near Cz) and a
  later fronto-central negativity (about 480-630 ms), with the subject's own amplitude,
  latencies and topography, trial-to-trial latency and amplitude jitter, and a game-specific
  latency shift.

Perception (human imperfection): the observer judges by the game's oracle (the SAP's
``outcome``), but misses errors (lapses), sees errors in correct actions (false alarms),
with a graded salience per state-action pair shared by observers plus an idiosyncratic
part, and errors of commission are more salient than errors of omission
(:class:`eeg.simulate_params.Perception`).

All parameters: :mod:`eeg.simulate_params`. Only the signal-to-noise is calibrated: one SNR
level per game (:mod:`eeg.calibration`, stored in ``eeg/data/calibration.json``), times each
subject's a-priori ``snr_factor``.

Randomness only through seeds / :class:`numpy.random.Generator`; the same seed gives the same
recording.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import warnings
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from pathlib import Path
from statistics import NormalDist

import numpy as np

from eeg.markers import format_marker
from eeg.montages import Montage, get_montage, standard_positions
from eeg.preprocessing import PreprocessingSettings, epoch_window
from eeg.simulate_params import (
    GAME_EFFECTS,
    PERCEPTION,
    POPULATION,
    WAVEFORMS,
    SubjectParams,
    draw_subject_params,
    model_digest,
)
from games.observed_agent import ACTION_INTERVAL_S, INITIAL_PAUSE_S, P_ERR, observation_session
from games.registration import GAME_SPECS
from games.sap import SAP

__all__ = [
    "COHORT5_SEED",
    "COHORT12_IDS",
    "COHORT12_SEED",
    "SIMULATED_DESCRIPTION_PREFIX",
    "SessionEffects",
    "SimulatedSubject",
    "cohort",
    "cohort12",
    "is_simulated",
    "simulate_recording",
    "simulate_session",
    "snr_levels",
]

logger = logging.getLogger(__name__)

SIMULATED_DESCRIPTION_PREFIX = "errp-lab simulated observer"
"""Start of ``raw.info["description"]`` in every session this module writes: how a stored
recording is known to be simulated (:func:`is_simulated`), wherever it came from."""


def is_simulated(description: str | None) -> bool:
    """Whether a recording's description says :mod:`eeg.simulate` wrote it."""
    return (description or "").startswith(SIMULATED_DESCRIPTION_PREFIX)


UV = 1e-6
COHORT5_SEED = 2021
"""Seed of the default 5-subject cohort (the paper's 5 subjects, ``S01``..``S05``)."""
COHORT12_SEED = 2022
"""Seed of the 12-subject cohort of the subjectivity tables."""
COHORT12_IDS = ("S01", "S02", "S03", "S04", "S05", "S06", "S07", "S08", "S09", "S12", "S15", "S16")
"""Subject ids of the 12-subject cohort (the ids of the paper's per-subject table)."""
CALIBRATION_FILE = Path(__file__).parent / "data" / "calibration.json"

_EVOKED_WINDOW_S = 1.1
W = WAVEFORMS


# --------------------------------------------------------------------------- helpers
def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


_NORMAL = NormalDist()


@lru_cache(maxsize=65536)
def _hash_normal(*parts) -> float:
    """A standard normal number fixed by ``parts`` (no global state)."""
    h = hashlib.blake2b("|".join(map(str, parts)).encode(), digest_size=8).digest()
    u = (int.from_bytes(h, "little") + 0.5) / 2.0**64
    return _NORMAL.inv_cdf(u)


def _gauss_topo(pos: np.ndarray, center: np.ndarray, sd: float) -> np.ndarray:
    d2 = ((pos - center[None, :]) ** 2).sum(axis=1)
    return np.exp(-d2 / (2.0 * sd**2))


class _Spatial:
    """Per (subject, montage) spatial structure: background mixing and topographies."""

    def __init__(self, params: SubjectParams, montage: Montage, cap_shift=(0.0, 0.0, 0.0)):
        pos = montage.positions() + np.asarray(cap_shift, dtype=float)[None, :]
        std = standard_positions()
        d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
        rho = params.reference_share
        corr = (1.0 - rho) * np.exp(-d / params.spatial_length_m) + rho
        self.mix = np.linalg.cholesky(corr + 1e-9 * np.eye(len(pos)))
        off = np.asarray(params.errp_center_offset_m)
        s = params.errp_spread_m
        self.ne = _gauss_topo(pos, std["FCz"] + off, s)
        self.pe = _gauss_topo(pos, std["Cz"] + off, W.pe_spread_factor * s)
        self.vep = _gauss_topo(pos, std["Oz"], W.vep_sd_m)
        self.p3 = _gauss_topo(pos, std["Pz"], W.p3_sd_m)
        self.blink = _gauss_topo(pos, std["Fpz"], W.blink_sd_m)
        self.alpha = np.stack(
            [_gauss_topo(pos, std["O1"], W.alpha_sd_m), _gauss_topo(pos, std["O2"], W.alpha_sd_m)]
        )
        self.n_channels = len(pos)


def _band_power(fun, lo: float, hi: float) -> float:
    f = np.linspace(lo, hi, 4001)
    return float(np.trapezoid(fun(f), f))


@dataclass(frozen=True)
class SessionEffects:
    """What differs between two recordings of the same observer (one per session).

    Drawn by :meth:`draw` for every :func:`simulate_recording` with the a-priori magnitudes
    of :class:`eeg.simulate_params.Population` (``session_*``); the default instance is the
    subject's average session (no shift, unit gains, no bad channel).

    Attributes
    ----------
    cap_shift_m : tuple of float
        Cap placement offset (x, y, z), metres: electrodes sit elsewhere over the sources.
    channel_gain : tuple of float or None
        Per-channel gain (electrode contact); None = all 1.
    background_factor : float
        Factor on the background (1/f and alpha) amplitude.
    errp_latency_shift_s : float
        Shift of the ErrP latency in this session.
    errp_amplitude_factor : float
        Factor on the ErrP amplitude in this session.
    bad_channel : int or None
        Index of a channel with poor contact (extra noise and mains), if any.
    """

    cap_shift_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    channel_gain: tuple[float, ...] | None = None
    background_factor: float = 1.0
    errp_latency_shift_s: float = 0.0
    errp_amplitude_factor: float = 1.0
    bad_channel: int | None = None

    @classmethod
    def draw(cls, rng: np.random.Generator, n_channels: int) -> SessionEffects:
        """A random session of the population's session-to-session variability."""
        P = POPULATION
        bad = int(rng.integers(n_channels)) if rng.random() < P.p_bad_channel else None
        return cls(
            cap_shift_m=tuple(float(v) for v in rng.normal(0.0, P.session_cap_shift_m, 3)),
            channel_gain=tuple(float(v) for v in rng.lognormal(0.0, P.session_gain_sd, n_channels)),
            background_factor=float(rng.lognormal(0.0, P.session_background_sd)),
            errp_latency_shift_s=float(rng.normal(0.0, P.session_latency_sd_s)),
            errp_amplitude_factor=float(rng.lognormal(0.0, P.session_amplitude_sd)),
            bad_channel=bad,
        )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["cap_shift_m"] = list(self.cap_shift_m)
        d["channel_gain"] = list(self.channel_gain) if self.channel_gain is not None else None
        return d


class _Generator:
    """Draws the continuous signal of one subject on one montage (volts)."""

    def __init__(self, params: SubjectParams, montage: Montage):
        self.p = params
        self.m = montage
        self.sfreq = montage.sfreq
        self.sp = _Spatial(params, montage)
        self._session_sp: dict[tuple, _Spatial] = {}
        beta = params.spectral_exponent
        fs = self.sfreq
        self._pink_c = (
            params.background_uv
            * UV
            / math.sqrt(2.0 / fs * _band_power(lambda f: f ** (-beta), 0.5, 40.0))
        )
        self._alpha_sd = W.alpha_bandwidth_hz
        self._alpha_c = (
            params.alpha_uv * UV / math.sqrt(2.0 / fs * self._alpha_sd * math.sqrt(2 * math.pi))
        )
        fc = W.drift_corner_hz
        self._drift_c = params.drift_uv * UV / math.sqrt(2.0 / fs * fc * math.atan(fs / 2 / fc))

    def spatial(self, session: SessionEffects) -> _Spatial:
        shift = tuple(session.cap_shift_m)
        if not any(shift):
            return self.sp
        if shift not in self._session_sp:
            self._session_sp = {shift: _Spatial(self.p, self.m, shift)}  # keep one
        return self._session_sp[shift]

    def background(self, n: int, rng: np.random.Generator, session: SessionEffects) -> np.ndarray:
        from scipy import fft as sfft

        p, fs = self.p, self.sfreq
        sp = self.spatial(session)
        bad_channel = session.bad_channel
        nch = sp.n_channels
        n_out, n = n, sfft.next_fast_len(n, real=True)  # generate a fast length, then cut
        freqs = np.fft.rfftfreq(n, 1.0 / fs)
        nf = len(freqs)
        scale = math.sqrt(n / 2.0)  # complex normals with E|X|^2 = n, like rfft(white noise)

        def cnormal(rows: int, cols: int) -> np.ndarray:
            z = rng.standard_normal((2, rows, cols), dtype=np.float32)
            return (z[0] + 1j * z[1]) * scale

        bg = session.background_factor
        pink_h = bg * self._pink_c * np.maximum(freqs, 0.1) ** (-p.spectral_exponent / 2.0)
        pink_h[0] = 0.0
        spec = sp.mix.astype(np.complex64) @ (cnormal(nch, nf) * pink_h.astype(np.float32))
        spec += cnormal(nch, nf) * np.float32(p.amp_noise_uv * UV)  # white amplifier noise
        # drift: only the bins below 3 Hz carry power
        k = int(np.searchsorted(freqs, 3.0))
        drift_h = self._drift_c / np.sqrt(1.0 + (freqs[1:k] / W.drift_corner_hz) ** 2)
        spec[:, 1:k] += cnormal(nch, k - 1) * drift_h
        # alpha: two sources (O1, O2), bins within 5 SD of the alpha frequency
        lo = int(np.searchsorted(freqs, p.alpha_hz - 5 * self._alpha_sd))
        hi = int(np.searchsorted(freqs, p.alpha_hz + 5 * self._alpha_sd))
        alpha_h = (
            bg
            * self._alpha_c
            * np.exp(-((freqs[lo:hi] - p.alpha_hz) ** 2) / (4 * self._alpha_sd**2))
        )
        spec[:, lo:hi] += sp.alpha.T @ (cnormal(2, hi - lo) * alpha_h)
        spec[:, 0] = 0.0
        data = sfft.irfft(spec, n=n, axis=1)[:, :n_out].astype(float)
        n = n_out
        # mains: common phase plus a small per-channel phase, per-channel amplitude
        w = 2 * math.pi * p.mains_hz
        t = np.arange(n) / fs + rng.uniform(0, 1)
        mains_amp = p.mains_uv * UV * math.sqrt(2) * rng.lognormal(0.0, 0.5, nch)
        phase = rng.normal(0.0, 0.3, nch)
        if bad_channel is not None:
            mains_amp[bad_channel] *= 10.0
        data += np.outer(mains_amp * np.cos(phase), np.sin(w * t))
        data += np.outer(mains_amp * np.sin(phase), np.cos(w * t))
        # blinks
        n_blinks = rng.poisson(p.blink_per_min / 60.0 * n / fs)
        if n_blinks:
            nw = int(0.6 * fs)
            for onset in rng.uniform(-0.3 * fs, n, n_blinks):
                s0 = int(math.ceil(onset))
                x = (s0 + np.arange(nw) - onset) / fs
                x = np.clip(x, 0.0, None) / W.blink_peak_s
                wave = x**3 * np.exp(3.0 * (1.0 - x))
                amp = p.blink_uv * UV * max(0.2, rng.normal(1.0, 0.2))
                lo, hi = max(0, s0), min(n, s0 + nw)
                if hi > lo:
                    data[:, lo:hi] += amp * sp.blink[:, None] * wave[None, lo - s0 : hi - s0]
        if bad_channel is not None:
            bad_uv = rng.uniform(*POPULATION.bad_channel_uv)
            data[bad_channel] += rng.standard_normal(n) * bad_uv * UV
        return data

    def gain(self, data: np.ndarray, session: SessionEffects) -> np.ndarray:
        """Apply the session's channel gains (electrode contact) to everything recorded."""
        if session.channel_gain is not None:
            data *= np.asarray(session.channel_gain)[:, None]
        return data

    def evoked(
        self,
        data: np.ndarray,
        onsets: np.ndarray,
        saps: list[SAP],
        perceived: np.ndarray,
        amp_factor: np.ndarray,
        rng: np.random.Generator,
        session: SessionEffects,
    ) -> None:
        """Add the evoked responses of all SAPs to ``data`` in place."""
        p, fs = self.p, self.sfreq
        sp = self.spatial(session)
        n_ev = len(saps)
        if n_ev == 0:
            return
        n = data.shape[1]
        nw = int(_EVOKED_WINDOW_S * fs)
        s0 = np.ceil(onsets * fs).astype(int)
        t = (s0[:, None] + np.arange(nw)[None, :]) / fs - onsets[:, None]  # (n_ev, nw)
        games = [s.game for s in saps]
        vep_scale = np.array(
            [GAME_EFFECTS[g].vep_scale * (1.0 if _agent_moved(s) else GAME_EFFECTS[g].stay_vep_factor)
             for g, s in zip(games, saps, strict=True)]
        )  # fmt: skip
        vep_amp = p.vep_uv * UV * vep_scale * rng.lognormal(0.0, W.vep_amplitude_jitter, n_ev)
        vep_lat = rng.normal(0.0, POPULATION.vep_latency_jitter_s, n_ev)
        p3_amp = p.p3_uv * UV * rng.lognormal(0.0, W.p3_amplitude_jitter, n_ev)
        p3_lat = W.p3_latency_s + rng.normal(0.0, W.p3_latency_jitter_s, n_ev)
        gain = np.array([p.snr_gain.get(g, 1.0) for g in games])
        errp_amp = (
            POPULATION.errp_uv * UV * gain * amp_factor * session.errp_amplitude_factor
            * rng.lognormal(0.0, p.amplitude_jitter, n_ev) * perceived
        )  # fmt: skip
        shift = np.array([GAME_EFFECTS[g].errp_latency_offset_s for g in games]) + rng.normal(
            0.0, p.latency_jitter_s, n_ev
        )
        ne_lat = p.errp_ne_latency_s + session.errp_latency_shift_s + shift

        def g(lat: np.ndarray, sd: float) -> np.ndarray:
            return np.exp(-((t - lat[:, None]) ** 2) / (2.0 * sd**2))

        vep = vep_amp[:, None] * sum(w * g(lat + vep_lat, sd) for lat, sd, w in W.vep_components)
        p3 = p3_amp[:, None] * g(p3_lat, W.p3_sd_s)
        ne = errp_amp[:, None] * (
            -g(ne_lat, W.ne_sd_s) - p.errp_late_ratio * g(ne_lat + p.errp_late_delay_s, W.late_sd_s)
        )
        pe = errp_amp[:, None] * p.errp_pe_ratio * g(ne_lat + p.errp_pe_delay_s, W.pe_sd_s)
        topo = np.stack([sp.vep, sp.p3, sp.ne, sp.pe])  # (4, n_ch)
        waves = np.stack([vep, p3, ne, pe])  # (4, n_ev, nw)
        for i in range(n_ev):
            lo, hi = max(0, s0[i]), min(n, s0[i] + nw)
            if hi <= lo:
                continue
            data[:, lo:hi] += topo.T @ waves[:, i, lo - s0[i] : hi - s0[i]]


def _agent_moved(sap: SAP) -> bool:
    # which components of the SAP state are the agent's position (did the agent move?)
    idx = GAME_SPECS[sap.game].agent_state_index
    if idx is None or len(sap.state) <= max(idx) or len(sap.next_state) <= max(idx):
        return sap.state != sap.next_state
    return any(sap.state[i] != sap.next_state[i] for i in idx)


# --------------------------------------------------------------------------- the subject
class SimulatedSubject:
    """A simulated observer.

    Parameters
    ----------
    params : SubjectParams
        Everything about this observer (see :mod:`eeg.simulate_params`).

    Examples
    --------
    >>> subject = cohort()[0]
    >>> raw = simulate_session(subject, "maze", n_actions=100, seed=1)   # doctest: +SKIP
    >>> epoch = subject.epoch_for(raw_saps[3], np.random.default_rng(0))  # doctest: +SKIP
    """

    def __init__(self, params: SubjectParams):
        self.params = params
        self._generators: dict[str, _Generator] = {}

    def __repr__(self) -> str:
        gains = ", ".join(f"{g}={v:.2f}" for g, v in sorted(self.params.snr_gain.items()))
        cal = "calibrated" if self.params.calibrated else "uncalibrated"
        return f"SimulatedSubject({self.subject_id!r}, seed={self.params.seed}, {cal}, snr_gain: {gains})"

    @property
    def subject_id(self) -> str:
        return self.params.subject_id

    @classmethod
    def from_seed(
        cls, subject_id: str, seed: int, *, snr_gain: dict[str, float] | None = None
    ) -> SimulatedSubject:
        """Draw a subject from the population; ``snr_gain`` default: the calibrated level of
        each game times the subject's ``snr_factor``."""
        params = draw_subject_params(subject_id, seed)
        if snr_gain is None:
            return cls(_with_levels(params))
        return cls(replace(params, snr_gain={k: float(v) for k, v in snr_gain.items()}))

    def with_snr_gain(
        self, snr_gain: dict[str, float], *, calibrated: bool = False
    ) -> SimulatedSubject:
        """A copy with other SNR gains (used by the calibration)."""
        return SimulatedSubject(
            replace(self.params, snr_gain=dict(snr_gain), calibrated=calibrated)
        )

    def to_dict(self) -> dict:
        return {"format": "errp-simulated-subject/v1", "params": self.params.to_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> SimulatedSubject:
        if data.get("format") != "errp-simulated-subject/v1":
            raise ValueError(f"not a simulated subject (format={data.get('format')!r})")
        return cls(SubjectParams.from_dict(data["params"]))

    def write_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=1), encoding="utf-8")
        return path

    def _gen(self, montage: str | Montage) -> _Generator:
        m = get_montage(montage)
        if m.name not in self._generators:
            self._generators[m.name] = _Generator(self.params, m)
        return self._generators[m.name]

    # ---------------------------------------------------------------- perception
    def salience(self, sap: SAP) -> tuple[float, float]:
        """How this observer perceives ``sap``.

        Returns
        -------
        p_errp : float
            Probability that the SAP evokes an ErrP.
        amplitude_factor : float
            Factor on the ErrP amplitude when it does (graded salience).
        """
        pp, P = self.params, PERCEPTION
        key = (sap.game, tuple(sap.state), int(sap.action))
        v = P.shared_sd * _hash_normal(P.stimulus_seed, *key) + P.subject_sd * _hash_normal(
            "subject", pp.seed, *key
        )
        if sap.outcome == "correct":
            base = _logit(pp.false_alarm_rate)
        elif sap.outcome == "commission":
            base, v = _logit(1.0 - pp.lapse_rate), v + P.commission_logit
        elif sap.outcome == "omission":
            base, v = _logit(1.0 - pp.lapse_rate), v + P.omission_logit
        else:
            raise ValueError(
                f"the simulated observer judges by the game's oracle: SAP outcome must be known, "
                f"got {sap.outcome!r} for {format_marker(sap)}"
            )
        return _sigmoid(base + v), math.exp(P.amplitude_slope * v)

    def perceive(self, sap: SAP, rng: np.random.Generator) -> tuple[bool, float]:
        """Draw whether this SAP evokes an ErrP in this trial; returns (errp, amplitude factor)."""
        p, a = self.salience(sap)
        return bool(rng.random() < p), a

    # ---------------------------------------------------------------- signals
    def raw_window_for(
        self,
        sap: SAP,
        rng: np.random.Generator,
        *,
        montage: str | Montage = "cyton_daisy",
        settings: PreprocessingSettings | None = None,
        session: SessionEffects | None = None,
    ) -> tuple[np.ndarray, int, bool]:
        """The raw signal around one SAP, as an online decoder would receive it.

        Returns
        -------
        window : ndarray, shape (n_channels, n_samples)
            Volts, from ``window_start - online_pad`` to ``tmax + online_pad`` around the onset.
        onset_index : int
            Sample of the onset inside ``window``.
        errp : bool
            Whether the simulated observer produced an ErrP (hidden truth, for tests only).
        """
        settings = settings or PreprocessingSettings()
        gen = self._gen(montage)
        fs = gen.sfreq
        pre = settings.online_pad - settings.window_start
        onset_index = int(round(pre * fs))
        n = onset_index + int(round((settings.tmax + settings.online_pad) * fs)) + 1
        session = session or SessionEffects()
        errp, amp = self.perceive(sap, rng)
        data = gen.background(n, rng, session)
        gen.evoked(
            data,
            np.array([onset_index / fs]),
            [sap],
            np.array([float(errp)]),
            np.array([amp]),
            rng,
            session,
        )
        return gen.gain(data, session), onset_index, errp

    def epoch_for(
        self,
        sap: SAP,
        rng: np.random.Generator,
        *,
        montage: str | Montage = "cyton_daisy",
        settings: PreprocessingSettings | None = None,
        session: SessionEffects | None = None,
    ) -> np.ndarray:
        """The single preprocessed epoch this observer would produce for ``sap``.

        The same generative model as :func:`simulate_recording`, on a short raw window that is
        filtered and cut exactly like the online path (:func:`eeg.preprocessing.epoch_window`),
        so a decoder trained on epochs of simulated sessions applies to it.

        Returns
        -------
        epoch : ndarray, shape (n_channels, n_times)
            Volts, band-passed, baseline-corrected, ``tmin..tmax`` of ``settings``.
        """
        settings = settings or PreprocessingSettings()
        window, onset_index, _ = self.raw_window_for(
            sap, rng, montage=montage, settings=settings, session=session
        )
        return epoch_window(window, self._gen(montage).sfreq, onset_index, settings)


# --------------------------------------------------------------------------- recordings
def simulate_recording(
    subject: SimulatedSubject,
    saps: list[SAP],
    *,
    montage: str | Montage = "cyton_daisy",
    seed: int | np.random.Generator | None = None,
    tail: float = 2.0,
    session: SessionEffects | None = None,
    return_truth: bool = False,
):
    """Simulate the continuous recording of an observer watching ``saps``.

    Parameters
    ----------
    subject : SimulatedSubject
    saps : list of SAP
        With onsets (s from the start of the recording) and known outcomes.
    montage : str or Montage
        ``"cyton_daisy"`` (16 ch, 125 Hz) or ``"cyton"`` (8 ch, 250 Hz).
    seed : int, Generator or None
        Randomness of this session (background, artefacts, trial variability, perception).
    tail : float
        Seconds recorded after the last onset.
    session : SessionEffects or None
        This recording's session effects; default drawn from ``seed``
        (:meth:`SessionEffects.draw`).
    return_truth : bool
        Also return the hidden truth (for tests and model checks only).

    Returns
    -------
    raw : mne.io.RawArray
        Volts, EEG channels with positions, one annotation per SAP (marker text, duration 0).
    truth : dict, only if ``return_truth``
        ``errp`` (bool array: an ErrP was generated), ``amplitude_factor`` (per SAP) and
        ``session`` (the :class:`SessionEffects`).
    """
    import mne

    m = get_montage(montage)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if any(s.onset is None for s in saps):
        raise ValueError("every SAP needs an onset to be simulated")
    onsets = np.array([float(s.onset) for s in saps])
    if len(onsets) and (np.any(np.diff(onsets) < 0) or onsets[0] < 0):
        raise ValueError("SAP onsets must be non-negative and non-decreasing")
    duration = (onsets[-1] if len(onsets) else 0.0) + tail
    n = int(math.ceil(duration * m.sfreq)) + 1
    gen = subject._gen(m)
    if session is None:
        session = SessionEffects.draw(rng, m.n_channels)
    draws = [subject.perceive(s, rng) for s in saps]
    perceived = np.array([d[0] for d in draws], dtype=float)
    amp = np.array([d[1] for d in draws], dtype=float)
    data = gen.background(n, rng, session)
    gen.evoked(data, onsets, saps, perceived, amp, rng, session)
    gen.gain(data, session)

    info = mne.create_info(list(m.ch_names), m.sfreq, ch_types="eeg")
    raw = mne.io.RawArray(data, info, verbose="error")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        raw.set_montage(m.to_mne(), verbose="error")
    raw.set_annotations(
        mne.Annotations(onsets, np.zeros(len(saps)), [format_marker(s) for s in saps]),
        verbose="error",
    )
    raw.info["description"] = (
        f"{SIMULATED_DESCRIPTION_PREFIX} {subject.subject_id} (seed {subject.params.seed}), "
        f"montage {m.name}"
    )
    if return_truth:
        return raw, {
            "errp": perceived.astype(bool),
            "amplitude_factor": amp,
            "session": session,
        }
    return raw


def simulate_session(
    subject: SimulatedSubject,
    game: str,
    n_actions: int,
    *,
    montage: str | Montage = "cyton_daisy",
    seed: int | None = None,
    p_err: float = P_ERR,
    interval: float = ACTION_INTERVAL_S,
    pause: float = INITIAL_PAUSE_S,
    return_truth: bool = False,
):
    """Simulate an open-loop observation session of ``game`` (the paper's protocol).

    The observed agent (:func:`games.observed_agent.observation_session`) takes the optimal
    action with probability ``1 - p_err``, else a random wrong one, one action every
    ``interval`` s after a ``pause``; the subject watches and :func:`simulate_recording`
    produces the EEG. ``seed`` drives both the agent and the EEG.

    Returns
    -------
    raw : mne.io.RawArray
        (and the truth dict if ``return_truth``; see :func:`simulate_recording`).
    """
    agent_seed, eeg_seed = np.random.SeedSequence(seed).spawn(2)
    saps = observation_session(
        game,
        n_actions=n_actions,
        p_err=p_err,
        interval=interval,
        pause=pause,
        seed=int(agent_seed.generate_state(1)[0]),
    )
    return simulate_recording(
        subject,
        saps,
        montage=montage,
        seed=np.random.default_rng(eeg_seed),
        return_truth=return_truth,
    )


# --------------------------------------------------------------------------- cohorts
@lru_cache(maxsize=1)
def _calibration() -> dict:
    if not CALIBRATION_FILE.exists():
        return {}
    return json.loads(CALIBRATION_FILE.read_text(encoding="utf-8"))


def snr_levels() -> tuple[dict[str, float], bool]:
    """The calibrated SNR level per game and whether it is valid for the current model.

    Read from ``eeg/data/calibration.json`` (written by ``python -m eeg.calibration``). If
    the file is missing or was made for other model constants, a warning is issued and the
    level is 1.0 (uncalibrated).
    """
    cal = _calibration()
    if not cal:
        warnings.warn(f"no calibration file {CALIBRATION_FILE}; SNR levels are 1.0", stacklevel=2)
        return {g: 1.0 for g in GAME_EFFECTS}, False
    if cal.get("model_digest") != model_digest():
        warnings.warn(
            "eeg/data/calibration.json was made for other model constants (stale); run "
            "`python -m eeg.calibration` to refresh it",
            stacklevel=2,
        )
        return {g: float(v) for g, v in cal["snr_level"].items()}, False
    return {g: float(v) for g, v in cal["snr_level"].items()}, True


def _with_levels(params: SubjectParams) -> SubjectParams:
    levels, ok = snr_levels()
    gain = {g: levels.get(g, 1.0) * params.snr_factor for g in GAME_EFFECTS}
    return replace(params, snr_gain=gain, calibrated=ok)


def _subject_seeds(n: int, seed: int) -> list[int]:
    return [int(c.generate_state(1)[0]) for c in np.random.SeedSequence(seed).spawn(n)]


def _make_cohort(ids: list[str], seed: int) -> list[SimulatedSubject]:
    return [
        SimulatedSubject(_with_levels(draw_subject_params(sid, s)))
        for sid, s in zip(ids, _subject_seeds(len(ids), seed), strict=True)
    ]


def cohort(n: int = 5, seed: int = COHORT5_SEED) -> list[SimulatedSubject]:
    """A cohort of ``n`` simulated subjects ``S01``, ``S02``, ... drawn from ``seed``.

    The default (5 subjects, :data:`COHORT5_SEED`) stands for the paper's 5 subjects; the
    calibration of the per-game SNR levels was made on it. Every subject's SNR gain in a
    game is that level times its own a-priori ``snr_factor``.
    """
    return _make_cohort([f"S{i + 1:02d}" for i in range(n)], seed)


def cohort12(seed: int = COHORT12_SEED) -> list[SimulatedSubject]:
    """The 12-subject cohort of the subjectivity analyses (ids :data:`COHORT12_IDS`); not
    used by the calibration, so its statistics are untuned."""
    return _make_cohort(list(COHORT12_IDS), seed)
