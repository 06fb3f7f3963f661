"""Modem presets: the rates, framing and frame-error curves of real acoustic modems.

Lives here: ``ModemPreset`` (byte rate, preamble, frame size, frames per packet, frame error
rate against SNR, and where each number comes from), the table ``MODEMS`` that
``comms.modem: NAME`` picks from, ``umodem_fh_fsk_per``, ns-3's packet error model of the
Micro-Modem's FH-FSK frame that the ``micromodem_fsk0`` curve is tabulated from,
``noncoherent_bfsk_fer``, the frame error rate of noncoherently detected binary FSK that the
``unetstack_fhbfsk`` curve is tabulated from, and
``FrameErrors``, the decoder that loses each frame of a reception with the curve's probability
at its SNR, independently (the channel calls it). Not here: applying a preset to a scenario
(``scenario/schema.py``: a preset fills the keys the scenario leaves out) or deciding which
receptions reach the decoder (``channel.py``).

Framing: a packet's payload occupies ``ceil(bytes / frame_bytes)`` frames of ``frame_bytes``
each (padded), at most ``frames_per_packet``; airtime = header + frames x frame_bytes at
``byte_rate``, plus ``preamble_s``. The byte rate is that of a full packet's data portion
(its bytes over its length), the preamble what the modem sends before it (the Micro-Modem's
PSK probe and null: 0.3 s, the difference between its 3.25 s signal and 2.95 s packet at PSK
rate 6, acomms.whoi.edu/micro-modem). The frame error curves give the probability that one
frame is lost at a given SNR (dB, signal over in-band noise), interpolated linearly and held
constant beyond their ends.

Sources
-------
- Frames per packet and frame sizes of the Micro-Modem's rates: Goby3
  ``src/acomms/modemdriver/mm_driver.cpp`` (``PACKET_FRAME_COUNT = {1, 3, 3, 2, 2, 8}``,
  ``PACKET_SIZE = {32, 64, 64, 256, 256, 256}`` for rates 0 to 5).
- Micro-Modem 2 PSK packet lengths: WHOI ros_acomms ``ros_acomms/src/mac_utils.py``
  ``PSK_ROS_FDP_Rates.FDP_MAX_BYTES_FOR_DATA_RATE``: rate 1 192 bytes in 3072 ms, rate 3 512
  bytes in 3072 ms, rate 5 2048 bytes in 3000 ms. With the 0.3 s probe these give burst rates of
  455, 1215 and 4965 bit/s, against WHOI's "rate 5 ~5000 bps" (acomms.whoi.edu/micro-modem).
- Micro-Modem PSK frame error rates against SNR: WHOI ros_acomms
  ``ros_acomms_modeling/src/sim_packet_performance_node.py`` (``rate1snr``/``rate1probability``,
  ``rate3...``, ``rate5...``), used there per frame exactly as here.
- Micro-Modem rate 0: FH-FSK at 80 bit/s, one 32-byte frame (acomms.whoi.edu/micro-modem:
  "80-5400 bps"; Goby3 ``abc_driver.cpp``: "0 ~= 80 bps"); its frame error rate from ns-3's
  ``UanPhyPerUmodem`` (``src/uan/model/uan-phy-gen.cc``: rate-1/2, constraint-length-9
  convolutional code with soft Viterbi decoding and a CRC that corrects one bit error).
- UnetStack's CONTROL channel (FH-BFSK), the default CONTROL channel of UnetStack-based modems
  such as Subnero's: its parameters as Unet audio (UnetStack's own software modem) lists them,
  org-arl/unet-blog ``_posts/2020-12-06-converting-your-laptop-to-a-janus-modem-using-unetaudio.md``
  at commit fb59729117d6 (2020-12-08; ``phy``: ``basebandRate 12000.0``; ``phy[1]``:
  ``frameLength = 18``, ``frameDuration 2.04``, ``dataRate 70.588234``, ``errorDetection
  true``, ``fecList [ICONV2]``, ``fmin = 9520.0``, ``fstep = 160.0``, ``hops = 13``,
  ``preamble = (480 samples)``; the post's current version,
  ``_posts/2020-12-06-converting-your-laptop-into-a-janus-modem-using-unetaudio.md``, keeps the
  ``phy[1]`` figures but not the baseband rate or the preamble) and
  ``_posts/2021-04-21-frequency-band-control-in-unetstack.md`` ("The default CONTROL channel in
  UnetStack-based modems is such an FHBFSK scheme"; "The effective bandwidth can be roughly
  taken as fstep x hops x 2": 4160 Hz). Its frame error rate: noncoherent binary FSK in white
  Gaussian noise, ``Pb = exp(-Eb/(2 N0)) / 2`` (Proakis and Salehi, *Digital Communications*,
  5th ed., 2008, noncoherent detection of binary orthogonal signals; MathWorks
  ``berawgn(5, 'fsk', 2, 'noncoherent')`` = 0.1029, the example of
  https://uk.mathworks.com/help/comm/ref/fskdemod.html, is this formula at 5 dB).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["MODEMS", "FrameErrors", "ModemPreset", "noncoherent_bfsk_fer", "umodem_fh_fsk_per"]


def _n_choose_k(n: int, k: int) -> float:
    return float(math.comb(n, k))


def umodem_fh_fsk_per(sinr_db: float, frame_bytes: int = 32) -> float:
    """Packet error rate of a Micro-Modem FH-FSK frame at ``sinr_db``: ns-3's
    ``UanPhyPerUmodem::CalcPer``, clipped to [0, 1].

    PER 0 at 10 dB and above, 1 at 6 dB and below; between, with ``p = 1 / (2 + Eb/N0)`` (Eb/N0
    taken as the SINR), the first-event error probabilities ``P_d = p^d sum_{k<d} C(d-1+k, k)
    (1-p)^k`` of the code's free distances ``d = 12, 14, ..., 26`` weighted by their
    multiplicities ``B_d`` give the bit error rate ``Pb``, and a frame of ``n`` bits survives
    with at most one bit error: ``PER = 1 - (1-Pb)^n - 288 Pb (1-Pb)^(n-1)`` (ns-3 writes 288,
    a 36-byte frame, for the one-error term whatever the size).

    Examples
    --------
    >>> round(umodem_fh_fsk_per(7.5), 2), round(umodem_fh_fsk_per(8.0), 3)
    (0.74, 0.066)
    """
    if sinr_db >= 10.0:
        return 0.0
    if sinr_db <= 6.0:
        return 1.0
    d = (12, 14, 16, 18, 20, 22, 24, 26, 28)
    bd = (33, 281, 2179, 15035, 105166, 692330, 4580007, 29692894, 190453145)
    ebno = 10.0 ** (sinr_db / 10.0)
    p = 1.0 / (2.0 + ebno)
    pb = 0.0
    for r in range(8):  # ns-3 sums the first eight terms
        sumd = sum(_n_choose_k(d[r] - 1 + k, k) * (1.0 - p) ** k for k in range(d[r]))
        pb += bd[r] * p ** d[r] * sumd
    bits = frame_bytes * 8
    per = 1.0 - (1.0 - pb) ** bits - _n_choose_k(288, 1) * pb * (1.0 - pb) ** (bits - 1)
    return min(1.0, max(0.0, per))


def noncoherent_bfsk_fer(snr_db: float, bandwidth_hz: float, bit_rate_bps: float,
                         frame_bits: int) -> float:
    """Frame error rate of noncoherently detected binary FSK: a frame of ``frame_bits``
    information bits is lost unless every bit is right.

    ``Eb/N0 = SNR * bandwidth_hz / bit_rate_bps`` (the signal's energy per information bit
    over the noise density, with ``SNR`` the signal over the noise in ``bandwidth_hz``), the bit
    error rate ``Pb = exp(-Eb/(2 N0)) / 2`` (Proakis and Salehi, *Digital Communications*, 5th
    ed., noncoherent binary orthogonal FSK in white Gaussian noise) and
    ``FER = 1 - (1 - Pb)^frame_bits``. No coding gain and no fading: a coded modem decodes at a
    lower SNR than this, a fading channel needs a higher one.

    Examples
    --------
    >>> round(noncoherent_bfsk_fer(-6.0, 4160.0, 18 * 8 / 2.04, 144), 4)  # unetstack_fhbfsk
    0.043
    """
    ebno = 10.0 ** (snr_db / 10.0) * bandwidth_hz / bit_rate_bps
    pb = 0.5 * math.exp(-ebno / 2.0)
    return 1.0 - (1.0 - pb) ** frame_bits


@dataclass(frozen=True)
class ModemPreset:
    """One rate of one modem, as ``comms.modem`` fills it in.

    Attributes
    ----------
    name, family, description : str
    byte_rate : float
        Bytes/s of a packet's data portion.
    preamble_s : float
        Airtime before the data (probe, null, synchronisation).
    frame_bytes : int
        Bytes per frame (the unit lost to SNR).
    frames_per_packet : int
        Frames a packet holds at most.
    fer_curve : tuple of (snr_db, fer)
        Frame error rate against SNR, increasing SNR.
    sources : tuple of str
        Where each number comes from.
    band : str
        The band the modem uses (the preset does not set ``comms.phy``; shown for reference).
    """

    name: str
    family: str
    description: str
    byte_rate: float
    preamble_s: float
    frame_bytes: int
    frames_per_packet: int
    fer_curve: tuple[tuple[float, float], ...]
    sources: tuple[str, ...]
    band: str

    @property
    def packet_bytes(self) -> int:
        """The largest payload a packet carries."""
        return self.frame_bytes * self.frames_per_packet

    @property
    def packet_airtime_s(self) -> float:
        """Airtime of a full packet (no header)."""
        return self.packet_bytes / self.byte_rate + self.preamble_s

    @property
    def burst_rate_bps(self) -> float:
        """User bits over the full packet's airtime (WHOI's "burst rate")."""
        return self.packet_bytes * 8 / self.packet_airtime_s


_GOBY = "Goby3 src/acomms/modemdriver/mm_driver.cpp: PACKET_FRAME_COUNT, PACKET_SIZE"
_WHOI = "acomms.whoi.edu/micro-modem: packet burst rates, PSK probe + null (3.25 s vs 2.95 s)"
_FDP = "WHOI ros_acomms ros_acomms/src/mac_utils.py: PSK_ROS_FDP_Rates (bytes, packet ms)"
_FER = ("WHOI ros_acomms ros_acomms_modeling/src/sim_packet_performance_node.py: "
        "rate{N}snr, rate{N}probability")
_BAND_PSK = "PSK, 5 kHz band (acomms.whoi.edu/micro-modem)"

_FSK0_SNR = tuple(6.0 + 0.25 * i for i in range(17))

_UNET_BLOG = "org-arl/unet-blog _posts/"
_UNET_PHY1 = (_UNET_BLOG + "2020-12-06-converting-your-laptop-to-a-janus-modem-using-"
              "unetaudio.md @ fb59729117d6: Unet audio's phy[1] (CONTROL) frameLength = 18, "
              "frameDuration 2.04 s, dataRate 70.588234, preamble 480 samples at basebandRate "
              "12000.0, fecList [ICONV2], FH-BFSK fmin 9520, fstep 160, hops 13")
_UNET_BAND = (_UNET_BLOG + "2021-04-21-frequency-band-control-in-unetstack.md: the default "
              "CONTROL channel of UnetStack-based modems is FH-BFSK; bandwidth ~ fstep x hops x "
              "2 = 4160 Hz")
_BFSK_PB = ("Proakis & Salehi, Digital Communications, 5th ed.: noncoherent binary FSK, Pb = "
            "exp(-Eb/2N0)/2 (= MathWorks berawgn(5,'fsk',2,'noncoherent') = 0.1029, "
            "uk.mathworks.com/help/comm/ref/fskdemod.html); frame of 144 bits lost on any bit "
            "error, no coding gain")
_UNET_BW_HZ = 160.0 * 13 * 2
_UNET_RATE_BPS = 18 * 8 / 2.04  # phy[1].dataRate: 70.588 bit/s
_UNET_SNR = tuple(-12.0 + 0.25 * i for i in range(49))

MODEMS: dict[str, ModemPreset] = {m.name: m for m in (
    ModemPreset(
        "micromodem_fsk0", "WHOI Micro-Modem", "rate 0: FH-FSK, 80 bit/s, one 32-byte frame",
        byte_rate=10.0, preamble_s=0.0, frame_bytes=32, frames_per_packet=1,
        fer_curve=tuple((s, round(umodem_fh_fsk_per(s), 6)) for s in _FSK0_SNR),
        sources=(_GOBY, _WHOI, "ns-3 src/uan/model/uan-phy-gen.cc: UanPhyPerUmodem (32-byte "
                 "frame)"),
        band="FH-FSK, 4 kHz band (acomms.whoi.edu/micro-modem)"),
    ModemPreset(
        "micromodem_psk1", "WHOI Micro-Modem", "rate 1: PSK, 3 frames of 64 bytes",
        byte_rate=192 / 3.072, preamble_s=0.3, frame_bytes=64, frames_per_packet=3,
        fer_curve=((-7.95718822832424, 1.0), (-7.60350310430977, 0.936666666666667),
                   (-7.23414218974915, 0.726666666666667), (-6.84530249111293, 0.17),
                   (-6.44364806498048, 0.02), (-6.01242663335914, 0.0)),
        sources=(_GOBY, _FDP, _WHOI, _FER.format(N=1)), band=_BAND_PSK),
    ModemPreset(
        "micromodem_psk3", "WHOI Micro-Modem", "rate 3: PSK, 2 frames of 256 bytes",
        byte_rate=512 / 3.072, preamble_s=0.3, frame_bytes=256, frames_per_packet=2,
        fer_curve=((-2.9215, 1.0), (-2.2806, 0.91), (-1.5853, 0.57), (-0.8275, 0.115),
                   (0.0044, 0.025)),
        sources=(_GOBY, _FDP, _WHOI, _FER.format(N=3)), band=_BAND_PSK),
    ModemPreset(
        "micromodem_psk5", "WHOI Micro-Modem", "rate 5: PSK, 8 frames of 256 bytes",
        byte_rate=2048 / 3.0, preamble_s=0.3, frame_bytes=256, frames_per_packet=8,
        fer_curve=((3.09699410930214, 1.0), (4.44256115246717, 0.135),
                   (6.01504558096942, 0.0)),
        sources=(_GOBY, _FDP, _WHOI, _FER.format(N=5)), band=_BAND_PSK),
    ModemPreset(
        "unetstack_fhbfsk", "UnetStack (Subnero)",
        "CONTROL channel: FH-BFSK, one 18-byte frame in 2.04 s (Unet audio's defaults)",
        byte_rate=18 / 2.0, preamble_s=480 / 12000.0, frame_bytes=18, frames_per_packet=1,
        fer_curve=tuple((s, round(noncoherent_bfsk_fer(s, _UNET_BW_HZ, _UNET_RATE_BPS, 144), 6))
                        for s in _UNET_SNR),
        sources=(_UNET_PHY1, _UNET_BAND, _BFSK_PB),
        band="FH-BFSK, 13 hops x 2 tones x 160 Hz from 9.52 kHz: 4.16 kHz (Unet audio)"),
)}
"""Every preset by name (``comms.modem``)."""


class FrameErrors:
    """The decoder's frame losses: each frame of a reception is lost with probability
    ``FER(snr)`` independently (WHOI ros_acomms ``sim_packet_performance_node``, per frame).

    Parameters
    ----------
    fer_curve : sequence of (snr_db, fer)
        Increasing SNR; linear interpolation, constant beyond the ends.
    frame_bytes : int or None
        Bytes per frame: a payload of ``B`` bytes occupies ``ceil(B / frame_bytes)`` frames
        (None: the whole payload is one frame).
    rng : numpy.random.Generator
        The decoder's own stream (``frames``).
    """

    def __init__(self, fer_curve: tuple[tuple[float, float], ...], frame_bytes: int | None,
                 rng: np.random.Generator) -> None:
        self.snr_db = np.array([p[0] for p in fer_curve], dtype=float)
        self.fer = np.array([p[1] for p in fer_curve], dtype=float)
        self.frame_bytes = frame_bytes
        self.rng = rng

    def frames(self, payload_bytes: int) -> int:
        """Frames a payload of ``payload_bytes`` occupies."""
        if self.frame_bytes is None:
            return 1
        return max(1, -(-payload_bytes // self.frame_bytes))

    def fer_at(self, snr_db: float) -> float:
        """Frame error rate at ``snr_db``."""
        return float(np.interp(snr_db, self.snr_db, self.fer))

    def decode(self, snr_db: float, frames: int) -> int:
        """How many of ``frames`` frames survive at ``snr_db`` (draws ``frames`` uniforms)."""
        fer = self.fer_at(snr_db)
        return int(np.count_nonzero(self.rng.random(frames) >= fer))
