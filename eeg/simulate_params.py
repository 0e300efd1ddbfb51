"""Every parameter of the simulated observer, in one documented place.

Three layers:

1. :data:`POPULATION` -- the distributions subjects are drawn from (:class:`Population`),
   :data:`WAVEFORMS` -- component shapes shared by all subjects, :data:`PERCEPTION` -- the
   salience model; each set a priori from physiology and published ERP/EEG figures (sources
   in the field docstrings). Nothing here was tuned to make a decoding metric come out.
2. :data:`GAME_EFFECTS` -- how the three games differ as visual stimuli (a priori).
3. Calibrated data -- only the signal-to-noise: one SNR level per game (the factor on the
   nominal ErrP amplitude), fitted by :mod:`eeg.calibration` so that the default 5-subject
   cohort's mean 10-fold within-game AUC matches the paper's, and stored as data in
   ``eeg/data/calibration.json`` with the procedure's settings. A subject's SNR gain in a
   game is that level times the subject's own a-priori ``snr_factor``. Runtime reads the file
   and never re-calibrates.

A subject is a :class:`SubjectParams` drawn with :func:`draw_subject_params` from a seed.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

__all__ = [
    "MODEL_VERSION",
    "GAME_EFFECTS",
    "POPULATION",
    "PERCEPTION",
    "WAVEFORMS",
    "GameEffects",
    "Perception",
    "Population",
    "SubjectParams",
    "Waveforms",
    "draw_subject_params",
    "model_digest",
]


MODEL_VERSION = "2"
"""Version of the generative model's equations (:mod:`eeg.simulate`); bump it when they change
so that stored calibrations are recognised as stale."""


@dataclass(frozen=True)
class Population:
    """Distributions of subject parameters. ``(lo, hi)`` means uniform on that interval.

    Every amplitude is in microvolts (µV) at the component's peak electrode; times in s.
    """

    background_uv: tuple[float, float] = (5.0, 10.0)
    """RMS (0.5-40 Hz) of the ongoing 1/f activity per channel. Eyes-open scalp EEG is
    typically 10-50 µV peak-to-peak (Niedermeyer's *Electroencephalography*, ch. 9), i.e.
    about 5-10 µV RMS once alpha and artefacts are counted separately."""
    spectral_exponent: tuple[float, float] = (1.0, 1.6)
    """Aperiodic exponent beta of the 1/f^beta power spectrum; 1-2 in 1-40 Hz scalp EEG
    (Donoghue et al. 2020, Nat. Neurosci., FOOOF)."""
    spatial_length_m: tuple[float, float] = (0.06, 0.10)
    """Length scale of the exponential spatial correlation exp(-d/L) of the background
    between electrodes; neighbouring 10-20 electrodes (about 6 cm apart) correlate at
    0.4-0.6 through volume conduction (Nunez & Srinivasan 2006, ch. 8)."""
    reference_share: tuple[float, float] = (0.2, 0.5)
    """Share of the background variance common to all channels: the reference electrode's
    own EEG (earlobe / SRB reference of the Cyton) appears on every channel."""
    alpha_hz: tuple[float, float] = (8.5, 11.5)
    """Individual alpha frequency (Klimesch 1999, Brain Res. Rev.: 10 +/- 1 Hz)."""
    alpha_uv: tuple[float, float] = (2.0, 6.0)
    """RMS of posterior alpha at O1/O2 with eyes open on a screen (alpha is attenuated by
    visual attention; Barry et al. 2007: eyes-open alpha roughly halves)."""
    blink_per_min: tuple[float, float] = (6.0, 16.0)
    """Spontaneous blink rate while watching a screen (Doughty 2001, Optom. Vis. Sci.:
    about 5-20 per minute, lower during visual tasks)."""
    blink_uv: tuple[float, float] = (80.0, 200.0)
    """Peak blink amplitude at Fpz (blinks are 100-200 µV at the frontal pole, decaying
    with distance from the eyes; Iwasaki et al. 2005)."""
    mains_hz: tuple[float, ...] = (50.0, 60.0)
    """Mains frequency, drawn per subject from these (the lab's country)."""
    mains_uv: tuple[float, float] = (0.5, 3.0)
    """Mains interference RMS per channel after the amplifier's common-mode rejection
    (OpenBCI Cyton, gel electrodes); each channel gets it times lognormal(0, 0.5)."""
    drift_uv: tuple[float, float] = (10.0, 40.0)
    """RMS of slow electrode drift (Lorentzian spectrum, corner 0.05 Hz), per channel."""
    amp_noise_uv: tuple[float, float] = (0.5, 1.2)
    """White amplifier + electrode noise RMS (ADS1299 input noise about 1 µVpp, electrode
    noise larger)."""
    session_cap_shift_m: float = 0.005
    """SD (per axis, metres) of where the cap sits in a session relative to the subject's
    mean placement; re-applied 10-20 caps land within about 1 cm (Atcherson et al. 2007,
    J. Neurosci. Methods 164:186)."""
    session_gain_sd: float = 0.10
    """SD of the log of each channel's gain in a session (electrode contact, gel)."""
    session_background_sd: float = 0.15
    """SD of the log of the background amplitude in a session (arousal, fatigue; test-retest
    of resting EEG power varies by 10-30 %, Salinsky et al. 1991, EEG Clin. Neurophysiol.)."""
    session_latency_sd_s: float = 0.015
    """SD of the session's shift of the ErrP latency (ERP latency test-retest differences of
    10-20 ms; Cassidy et al. 2012, Psychophysiology)."""
    session_amplitude_sd: float = 0.15
    """SD of the log of the session's ErrP amplitude factor (ERP amplitude test-retest)."""
    p_bad_channel: float = 0.15
    """Probability that a session has one bad channel (poor contact)."""
    bad_channel_uv: tuple[float, float] = (15.0, 40.0)
    """Extra white noise RMS on the bad channel (its mains pickup is also x10)."""

    vep_uv: tuple[float, float] = (3.0, 6.0)
    """Occipital visual response to every displayed action (N1 peak at Oz). Onset/offset
    transients of small moving objects evoke P1/N1 of a few µV (Odom et al. 2016 ISCEV)."""
    vep_latency_jitter_s: float = 0.010
    """Trial-to-trial latency jitter of the visual response."""
    p3_uv: tuple[float, float] = (1.0, 3.0)
    """Centro-parietal positivity (P3-like, 300-450 ms at Pz) to every evaluated action;
    the error response adds to it (Chavarriaga & Millan 2010; Ferrez & Millan 2008)."""
    errp_uv: float = 5.0
    """Nominal fronto-central negativity of the ErrP at FCz before the subject's SNR gain.
    Observation ErrPs in grand averages are about 4-8 µV at FCz (Chavarriaga & Millan 2010,
    IEEE TNSRE 18:381; Ferrez & Millan 2008)."""
    errp_pe_ratio: tuple[float, float] = (1.0, 1.6)
    """Amplitude of the positivity (about 300-450 ms) relative to the negativity."""
    errp_late_ratio: tuple[float, float] = (0.4, 0.8)
    """Amplitude of the later negativity (about 500-600 ms) relative to the negativity."""
    errp_ne_latency_s: tuple[float, float] = (0.22, 0.29)
    """Peak latency of the fronto-central negativity (about 250 ms)."""
    errp_pe_delay_s: tuple[float, float] = (0.10, 0.17)
    """Delay of the positivity peak after the negativity (so about 330-460 ms)."""
    errp_late_delay_s: tuple[float, float] = (0.26, 0.34)
    """Delay of the later negativity after the first one (so about 480-630 ms)."""
    errp_center_sd_m: float = 0.010
    """SD of the subject's topography centre around FCz (individual anatomy), metres."""
    errp_spread_m: tuple[float, float] = (0.05, 0.08)
    """Spatial spread (Gaussian SD on the scalp) of the ErrP components, metres."""
    latency_jitter_s: tuple[float, float] = (0.02, 0.05)
    """SD of the ErrP's trial-to-trial latency jitter."""
    amplitude_jitter: tuple[float, float] = (0.2, 0.4)
    """SD of the log of the ErrP's trial-to-trial amplitude factor (lognormal)."""

    lapse_rate: tuple[float, float] = (0.02, 0.08)
    """Base probability of not noticing an error (no ErrP), before salience."""
    false_alarm_rate: tuple[float, float] = (0.01, 0.05)
    """Base probability of an ErrP to a correct action, before salience."""
    snr_factor_sd: float = 0.25
    """SD of the log of the subject's own SNR factor (its ErrP amplitude relative to the
    cohort's level; single-subject ErrP amplitudes vary about two-fold between people,
    Chavarriaga & Millan 2010, Fig. 3)."""


POPULATION = Population()


@dataclass(frozen=True)
class Waveforms:
    """Shapes shared by every subject: component widths, latencies and scalp spreads.

    Each evoked component is a Gaussian in time (peak latency, SD) times a Gaussian
    topography on the scalp (centre electrode, SD in metres); the subject-specific parts
    (amplitudes, ErrP latencies, ErrP centre and spread) are in :class:`SubjectParams`.
    """

    ne_sd_s: float = 0.04
    """SD of the ErrP negativity (it lasts about 100 ms)."""
    pe_sd_s: float = 0.09
    """SD of the error positivity (Pe / P3-like, lasting 200-400 ms; Falkenstein et al.
    2000, Clin. Neurophysiol.; Polich 2007)."""
    late_sd_s: float = 0.08
    """SD of the later negativity (about 200 ms)."""
    pe_spread_factor: float = 1.2
    """The positivity's scalp spread relative to the subject's ErrP spread (it is broader,
    centro-parietal)."""
    vep_components: tuple[tuple[float, float, float], ...] = (
        (0.10, 0.015, 0.7),
        (0.17, 0.025, -1.0),
        (0.25, 0.04, 0.6),
    )
    """Visual response components P1, N1, P2 as (latency s, SD s, weight relative to the N1
    amplitude ``vep_uv``); Odom et al. 2016 (ISCEV) pattern-onset latencies."""
    vep_sd_m: float = 0.05
    """Scalp spread of the visual response around Oz."""
    vep_amplitude_jitter: float = 0.15
    """SD of the log of the visual response's trial-to-trial amplitude factor."""
    p3_latency_s: float = 0.35
    """Peak latency of the positivity to every evaluated action (at Pz)."""
    p3_sd_s: float = 0.07
    p3_latency_jitter_s: float = 0.03
    p3_amplitude_jitter: float = 0.3
    p3_sd_m: float = 0.07
    """Scalp spread of that positivity around Pz."""
    blink_peak_s: float = 0.10
    """Time from blink onset to the artefact's peak (gamma-shaped, k = 3)."""
    blink_sd_m: float = 0.045
    """Scalp spread of the blink artefact around Fpz."""
    alpha_bandwidth_hz: float = 0.8
    """SD of the alpha peak in the spectrum."""
    alpha_sd_m: float = 0.06
    """Scalp spread of each alpha source around O1 and O2."""
    drift_corner_hz: float = 0.05
    """Corner frequency of the drift's Lorentzian spectrum."""


WAVEFORMS = Waveforms()


@dataclass(frozen=True)
class Perception:
    """How the observer perceives an action (graded salience; a priori values).

    For an error SAP the probability of an ErrP is
    ``sigmoid(logit(1 - lapse) + type_logit + shared_sd*z_sap + subject_sd*z_subject_sap)``;
    for a correct SAP ``sigmoid(logit(false_alarm) + shared_sd*z'_sap + subject_sd*z'_...)``.
    ``z`` are standard normal numbers fixed per SAP (game, state, action): ``z_sap`` is the
    same for every observer (the stimulus), ``z_subject_sap`` is the observer's own. An ErrP,
    when it occurs, has its amplitude multiplied by ``exp(amplitude_slope * v)`` with ``v``
    the salience term above without the base rate (so salient errors give larger ErrPs).
    """

    commission_logit: float = 0.5
    """Salience offset of errors of commission (moving to a wrong cell is conspicuous)."""
    omission_logit: float = -0.5
    """Salience offset of errors of omission (staying in place is less conspicuous)."""
    shared_sd: float = 0.6
    """SD (logits) of the stimulus-driven salience shared by observers."""
    subject_sd: float = 0.4
    """SD (logits) of each observer's idiosyncratic salience of a SAP."""
    amplitude_slope: float = 0.3
    """How salience scales the ErrP amplitude (log-amplitude per logit)."""
    stimulus_seed: int = 20210
    """Seed of the shared per-SAP salience (the same for every cohort)."""


PERCEPTION = Perception()


@dataclass(frozen=True)
class GameEffects:
    """How a game looks to the observer (a priori, from the games' rendering)."""

    vep_scale: float
    """Visual response relative to the subject's ``vep_uv`` (how much of the screen changes:
    Wobble moves a cursor along one row; Catch moves the egg and the cart; Maze moves the
    agent in 2-D)."""
    stay_vep_factor: float
    """Visual response factor when the agent stays in place (omission: a wall-bump blink in
    Maze, only the falling egg in Catch, Wobble never stays)."""
    errp_latency_offset_s: float
    """Shift of the ErrP latency in this game (how long judging the action takes: a 1-D
    cursor is judged faster than a 2-D maze move)."""


GAME_EFFECTS: dict[str, GameEffects] = {
    "wobble": GameEffects(vep_scale=0.6, stay_vep_factor=0.6, errp_latency_offset_s=-0.02),
    "catch": GameEffects(vep_scale=1.0, stay_vep_factor=0.7, errp_latency_offset_s=0.0),
    "maze": GameEffects(vep_scale=0.9, stay_vep_factor=0.5, errp_latency_offset_s=0.02),
}


@dataclass(frozen=True)
class SubjectParams:
    """One simulated observer's parameters (units as in :class:`Population`).

    ``snr_factor`` is the subject's own (a priori) SNR relative to the cohort; ``snr_gain``
    maps each game to the factor on the nominal ErrP amplitude (:attr:`Population.errp_uv`),
    set to the calibrated level of the game times ``snr_factor`` (:mod:`eeg.simulate`).
    """

    subject_id: str
    seed: int
    background_uv: float
    spectral_exponent: float
    spatial_length_m: float
    reference_share: float
    alpha_hz: float
    alpha_uv: float
    blink_per_min: float
    blink_uv: float
    mains_hz: float
    mains_uv: float
    drift_uv: float
    amp_noise_uv: float
    vep_uv: float
    p3_uv: float
    errp_pe_ratio: float
    errp_late_ratio: float
    errp_ne_latency_s: float
    errp_pe_delay_s: float
    errp_late_delay_s: float
    errp_center_offset_m: tuple[float, float, float]
    errp_spread_m: float
    latency_jitter_s: float
    amplitude_jitter: float
    lapse_rate: float
    false_alarm_rate: float
    snr_factor: float = 1.0
    snr_gain: dict[str, float] = field(default_factory=dict)
    calibrated: bool = False

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["errp_center_offset_m"] = list(self.errp_center_offset_m)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SubjectParams:
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown subject parameter(s): {', '.join(sorted(unknown))}")
        d = dict(data)
        d["errp_center_offset_m"] = tuple(d["errp_center_offset_m"])
        d["snr_gain"] = {str(k): float(v) for k, v in d.get("snr_gain", {}).items()}
        return cls(**d)

    def digest(self) -> str:
        """Hash of the subject's parameters except ``snr_gain`` / ``calibrated``."""
        d = self.to_dict()
        d.pop("snr_gain")
        d.pop("calibrated")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def model_digest() -> str:
    """Hash of the model version and the shared constants (:data:`POPULATION`,
    :data:`WAVEFORMS`, :data:`PERCEPTION`, :data:`GAME_EFFECTS`): when it changes, a stored
    calibration is stale."""
    d = {
        "version": MODEL_VERSION,
        "population": asdict(POPULATION),
        "waveforms": asdict(WAVEFORMS),
        "perception": asdict(PERCEPTION),
        "games": {g: asdict(e) for g, e in sorted(GAME_EFFECTS.items())},
    }
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def draw_subject_params(
    subject_id: str, seed: int, population: Population = POPULATION
) -> SubjectParams:
    """Draw one subject from the population (deterministic in ``seed``); uncalibrated."""
    rng = np.random.default_rng(seed)

    def u(rang: tuple[float, float]) -> float:
        return float(rng.uniform(*rang))

    return SubjectParams(
        subject_id=subject_id,
        seed=int(seed),
        background_uv=u(population.background_uv),
        spectral_exponent=u(population.spectral_exponent),
        spatial_length_m=u(population.spatial_length_m),
        reference_share=u(population.reference_share),
        alpha_hz=u(population.alpha_hz),
        alpha_uv=u(population.alpha_uv),
        blink_per_min=u(population.blink_per_min),
        blink_uv=u(population.blink_uv),
        mains_hz=float(rng.choice(population.mains_hz)),
        mains_uv=u(population.mains_uv),
        drift_uv=u(population.drift_uv),
        amp_noise_uv=u(population.amp_noise_uv),
        vep_uv=u(population.vep_uv),
        p3_uv=u(population.p3_uv),
        errp_pe_ratio=u(population.errp_pe_ratio),
        errp_late_ratio=u(population.errp_late_ratio),
        errp_ne_latency_s=u(population.errp_ne_latency_s),
        errp_pe_delay_s=u(population.errp_pe_delay_s),
        errp_late_delay_s=u(population.errp_late_delay_s),
        errp_center_offset_m=tuple(float(v) for v in rng.normal(0, population.errp_center_sd_m, 3)),
        errp_spread_m=u(population.errp_spread_m),
        latency_jitter_s=u(population.latency_jitter_s),
        amplitude_jitter=u(population.amplitude_jitter),
        lapse_rate=u(population.lapse_rate),
        false_alarm_rate=u(population.false_alarm_rate),
        snr_factor=float(rng.lognormal(0.0, population.snr_factor_sd)),
    )
