//! Reference trajectories `xd(t)` with their exact first and second derivatives.
//!
//! A [`SinusoidalReference`] gives every position coordinate `offset + A·sin(Ωt)` or
//! `offset + A·cos(Ωt)` with one shared Ω (the helicopter's default, docs/design.md §3, is
//! θd = 10°·sin(t), ψd = 15°·cos(t)); each environment picks its own channels.
//!
//! An amplitude given as a whole number of degrees is kept as `D × (π/180)` and applied as
//! `(D·wave)·(π/180)`, the way the original notebook writes its reference, so the two agree to
//! the last bit or two; any other amplitude is applied as `(A·wave)·1`.

/// Degrees to radians, `π / 180`, as c4dynamics' `d2r = np.pi / 180`.
pub const DEG_TO_RAD: f64 = std::f64::consts::PI / 180.0;

/// A desired trajectory for the `n` position-like coordinates of a plant.
pub trait Reference {
    /// Number of position-like coordinates `n` (length of each output slice).
    fn positions(&self) -> usize;

    /// Writes `xd(t)`, `ẋd(t)`, `ẍd(t)` into the three slices (each of length
    /// [`positions`](Self::positions)).
    fn sample(&self, t: f64, xd: &mut [f64], dxd: &mut [f64], ddxd: &mut [f64]);
}

/// Waveform of one channel of a [`SinusoidalReference`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wave {
    /// `A·sin(Ωt)`.
    Sin,
    /// `A·cos(Ωt)`.
    Cos,
}

/// One channel: a waveform, its amplitude (stored as `coefficient × scale`) and the operating
/// point it oscillates about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel {
    /// Waveform.
    pub wave: Wave,
    /// Amplitude in units of `scale` (degrees when `scale` is [`DEG_TO_RAD`]).
    pub coefficient: f64,
    /// Unit conversion applied last (`1.0` or [`DEG_TO_RAD`]).
    pub scale: f64,
    /// Constant added to the position (not to its derivatives); `0` by default.
    pub offset: f64,
}

impl Channel {
    /// A channel of amplitude `amplitude` (rad). A whole number of degrees `D` with
    /// `D · (π/180) == amplitude` is stored as `(D, π/180)` so evaluation follows c4dynamics'
    /// operation order; any other amplitude as `(amplitude, 1)`.
    pub fn new(wave: Wave, amplitude: f64) -> Self {
        let degrees = (amplitude / DEG_TO_RAD).round();
        if amplitude != 0.0 && degrees.abs() <= 3600.0 && degrees * DEG_TO_RAD == amplitude {
            Self {
                wave,
                coefficient: degrees,
                scale: DEG_TO_RAD,
                offset: 0.0,
            }
        } else {
            Self {
                wave,
                coefficient: amplitude,
                scale: 1.0,
                offset: 0.0,
            }
        }
    }

    /// `A·sin(Ωt)` of amplitude `amplitude`.
    pub fn sin(amplitude: f64) -> Self {
        Self::new(Wave::Sin, amplitude)
    }

    /// `A·cos(Ωt)` of amplitude `amplitude`.
    pub fn cos(amplitude: f64) -> Self {
        Self::new(Wave::Cos, amplitude)
    }

    /// The same channel about `offset` instead of 0.
    pub fn about(mut self, offset: f64) -> Self {
        self.offset = offset;
        self
    }

    /// Amplitude in radians (`coefficient · scale`).
    pub fn amplitude(&self) -> f64 {
        self.coefficient * self.scale
    }
}

/// Sinusoids of a shared angular frequency Ω, one [`Channel`] per position coordinate, with
/// exact derivatives (`cos` computed directly, never as a shifted `sin`).
#[derive(Debug, Clone, PartialEq)]
pub struct SinusoidalReference {
    channels: Vec<Channel>,
    omega: f64,
}

impl SinusoidalReference {
    /// A reference from explicit channels and angular frequency `omega` (rad/s).
    pub fn new(channels: Vec<Channel>, omega: f64) -> Self {
        Self { channels, omega }
    }

    /// The channels, in coordinate order.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// The channels, to change amplitudes and offsets in place.
    pub fn channels_mut(&mut self) -> &mut [Channel] {
        &mut self.channels
    }

    /// The angular frequency Ω (rad/s).
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// Sets the angular frequency Ω (rad/s).
    pub fn set_omega(&mut self, omega: f64) {
        self.omega = omega;
    }
}

impl Reference for SinusoidalReference {
    fn positions(&self) -> usize {
        self.channels.len()
    }

    /// # Panics
    /// If a slice is shorter than [`positions`](Reference::positions).
    #[inline]
    fn sample(&self, t: f64, xd: &mut [f64], dxd: &mut [f64], ddxd: &mut [f64]) {
        self.sample_body(t, xd, dxd, ddxd);
    }
}

impl SinusoidalReference {
    fn sample_body(&self, t: f64, xd: &mut [f64], dxd: &mut [f64], ddxd: &mut [f64]) {
        let w = self.omega;
        let phase = w * t;
        let (s, c) = phase.sin_cos();
        let n = self.channels.len();
        // Sliced once, so the loop has no bounds checks.
        let outputs = xd[..n].iter_mut().zip(&mut dxd[..n]).zip(&mut ddxd[..n]);
        for (ch, ((xd, dxd), ddxd)) in self.channels.iter().zip(outputs) {
            let a = ch.coefficient;
            let aw = a * w;
            let aww = aw * w;
            let (x, dx, ddx) = match ch.wave {
                // d/dt A sin = AΩ cos, d²/dt² = −AΩ² sin
                Wave::Sin => (a * s, aw * c, -aww * s),
                // d/dt A cos = −AΩ sin, d²/dt² = −AΩ² cos
                Wave::Cos => (a * c, -aw * s, -aww * c),
            };
            *xd = x * ch.scale + ch.offset;
            *dxd = dx * ch.scale;
            *ddxd = ddx * ch.scale;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const THETA_AMP: f64 = 10.0 * DEG_TO_RAD;
    const PSI_AMP: f64 = 15.0 * DEG_TO_RAD;

    /// θd = a·sin(Ωt), ψd = b·cos(Ωt), the helicopter's shape.
    fn sin_cos(a: f64, b: f64, omega: f64) -> SinusoidalReference {
        SinusoidalReference::new(vec![Channel::sin(a), Channel::cos(b)], omega)
    }

    fn helicopter_default() -> SinusoidalReference {
        sin_cos(THETA_AMP, PSI_AMP, 1.0)
    }

    fn sample(r: &SinusoidalReference, t: f64) -> [[f64; 2]; 3] {
        let mut out = [[0.0; 2]; 3];
        let [a, b, c] = &mut out;
        r.sample(t, a, b, c);
        out
    }

    #[test]
    fn default_amplitudes_are_whole_degrees() {
        assert_eq!(THETA_AMP, 0.17453292519943295); // 10 * (np.pi / 180) in Python
        assert_eq!(PSI_AMP, 0.2617993877991494); // psi_ref at t = 0 in the reference
        let r = helicopter_default();
        assert_eq!(r.channels()[0].coefficient, 10.0);
        assert_eq!(r.channels()[1].coefficient, 15.0);
        assert_eq!(r.channels()[0].scale, DEG_TO_RAD);
        // A non-degree amplitude is kept as given.
        let other = Channel::new(Wave::Sin, 0.2);
        assert_eq!((other.coefficient, other.scale), (0.2, 1.0));
        assert_eq!(Channel::new(Wave::Cos, 0.0).amplitude(), 0.0);
    }

    #[test]
    fn values_and_exact_derivatives() {
        let r = sin_cos(0.2, 0.3, 2.0);
        let t = 0.7;
        let [x, dx, ddx] = sample(&r, t);
        let (s, c) = ((2.0 * t).sin(), (2.0 * t).cos());
        assert_eq!(x, [0.2 * s, 0.3 * c]);
        assert_eq!(dx, [0.2 * 2.0 * c, -(0.3 * 2.0) * s]);
        assert_eq!(ddx, [-(0.2 * 4.0) * s, -(0.3 * 4.0) * c]);
        // Central finite differences agree with the analytic derivatives.
        let e = 1e-6;
        let [xp, dxp, _] = sample(&r, t + e);
        let [xm, dxm, _] = sample(&r, t - e);
        for i in 0..2 {
            assert!(((xp[i] - xm[i]) / (2.0 * e) - dx[i]).abs() < 1e-8);
            assert!(((dxp[i] - dxm[i]) / (2.0 * e) - ddx[i]).abs() < 1e-8);
        }
    }

    /// The reference is the platform's `sin`/`cos` to the bit: every 1 ms sample of 100 s,
    /// for the helicopter's default and two other references.
    #[test]
    fn samples_match_the_platform_sin_cos() {
        for r in [
            helicopter_default(),
            sin_cos(0.2, 0.3, 2.0),
            sin_cos(THETA_AMP, -0.1, 0.7),
        ] {
            for k in 0..=100_000u32 {
                let t = f64::from(k) * 1e-3;
                let phase = r.omega() * t;
                let (s, c) = (
                    std::hint::black_box(phase).sin(),
                    std::hint::black_box(phase).cos(),
                );
                let [x, dx, ddx] = sample(&r, t);
                for (i, ch) in r.channels().iter().enumerate() {
                    let (a, aw) = (ch.coefficient, ch.coefficient * r.omega());
                    let aww = aw * r.omega();
                    let want = match ch.wave {
                        Wave::Sin => [a * s, aw * c, -aww * s],
                        Wave::Cos => [a * c, -aw * s, -aww * c],
                    }
                    .map(|v| v * ch.scale);
                    let got = [x[i], dx[i], ddx[i]];
                    assert_eq!(
                        got.map(f64::to_bits),
                        want.map(f64::to_bits),
                        "t = {t}, i = {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn default_at_zero() {
        let [x, dx, ddx] = sample(&helicopter_default(), 0.0);
        assert_eq!(x, [0.0, PSI_AMP]);
        assert_eq!(dx, [THETA_AMP, -0.0]);
        assert_eq!(ddx, [-0.0, -PSI_AMP]);
    }

    #[test]
    fn an_offset_moves_the_position_only() {
        let r = SinusoidalReference::new(vec![Channel::sin(0.2).about(1.0)], 2.0);
        let (mut x, mut dx, mut ddx) = ([0.0], [0.0], [0.0]);
        r.sample(0.3, &mut x, &mut dx, &mut ddx);
        let s = (0.6f64).sin();
        assert_eq!(x[0], 0.2 * s + 1.0);
        assert_eq!(dx[0], 0.2 * 2.0 * (0.6f64).cos());
        assert_eq!(ddx[0], -(0.2 * 2.0 * 2.0) * s);
    }
}
