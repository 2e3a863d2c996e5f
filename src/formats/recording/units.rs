//! How a recording file's columns are read: the units of each sensor (converted at load), and
//! the body's axes among the file's (`--axes`).

use std::str::FromStr;

use crate::formats::FormatError;

/// Unit of the gyro columns in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GyroUnit {
    #[default]
    RadPerS,
    DegPerS,
}

impl GyroUnit {
    /// The spelling `--gyro-unit` accepts.
    pub fn name(self) -> &'static str {
        match self {
            GyroUnit::RadPerS => "rad/s",
            GyroUnit::DegPerS => "deg/s",
        }
    }

    /// Factor to rad/s.
    pub fn to_rad_per_s(self) -> f64 {
        match self {
            GyroUnit::RadPerS => 1.0,
            GyroUnit::DegPerS => std::f64::consts::PI / 180.0,
        }
    }
}

impl FromStr for GyroUnit {
    type Err = FormatError;
    fn from_str(s: &str) -> Result<Self, FormatError> {
        match s {
            "rad/s" => Ok(GyroUnit::RadPerS),
            "deg/s" => Ok(GyroUnit::DegPerS),
            _ => Err(FormatError::InvalidValue {
                value: s.to_string(),
                message: "unknown gyro unit; expected rad/s or deg/s".into(),
            }),
        }
    }
}

/// Unit of the magnetometer columns in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MagUnit {
    #[default]
    MicroTesla,
    NanoTesla,
    MilliGauss,
    Gauss,
}

impl MagUnit {
    pub(crate) const ALL: [MagUnit; 4] = [
        MagUnit::MicroTesla,
        MagUnit::NanoTesla,
        MagUnit::MilliGauss,
        MagUnit::Gauss,
    ];

    /// Factor to µT.
    pub fn to_micro_tesla(self) -> f64 {
        match self {
            MagUnit::MicroTesla => 1.0,
            MagUnit::NanoTesla => 1e-3,
            MagUnit::MilliGauss => 0.1,
            MagUnit::Gauss => 100.0,
        }
    }

    /// The spelling `--mag-unit` accepts.
    pub fn name(self) -> &'static str {
        match self {
            MagUnit::MicroTesla => "uT",
            MagUnit::NanoTesla => "nT",
            MagUnit::MilliGauss => "mG",
            MagUnit::Gauss => "gauss",
        }
    }
}

impl FromStr for MagUnit {
    type Err = FormatError;
    fn from_str(s: &str) -> Result<Self, FormatError> {
        match s {
            "uT" | "µT" => Ok(MagUnit::MicroTesla),
            "nT" => Ok(MagUnit::NanoTesla),
            "mG" => Ok(MagUnit::MilliGauss),
            "gauss" | "G" => Ok(MagUnit::Gauss),
            _ => Err(FormatError::InvalidValue {
                value: s.to_string(),
                message: "unknown magnetometer unit; expected uT, nT, mG or gauss".into(),
            }),
        }
    }
}

/// Unit of the accelerometer columns in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AccUnit {
    #[default]
    MetersPerS2,
    /// Standard gravity, 9.80665 m/s², as many IMUs log their accelerometer.
    G,
    MilliG,
}

/// Standard gravity, the g of an accelerometer's datasheet, m/s².
pub(crate) const STANDARD_GRAVITY: f64 = 9.80665;

impl AccUnit {
    pub(crate) const ALL: [AccUnit; 3] = [AccUnit::MetersPerS2, AccUnit::G, AccUnit::MilliG];

    /// Factor to m/s².
    pub fn to_meters_per_s2(self) -> f64 {
        match self {
            AccUnit::MetersPerS2 => 1.0,
            AccUnit::G => STANDARD_GRAVITY,
            AccUnit::MilliG => STANDARD_GRAVITY / 1000.0,
        }
    }

    /// The spelling `--acc-unit` accepts.
    pub fn name(self) -> &'static str {
        match self {
            AccUnit::MetersPerS2 => "m/s^2",
            AccUnit::G => "g",
            AccUnit::MilliG => "mg",
        }
    }
}

impl FromStr for AccUnit {
    type Err = FormatError;
    fn from_str(s: &str) -> Result<Self, FormatError> {
        match s {
            "m/s^2" | "m/s2" | "m/s²" => Ok(AccUnit::MetersPerS2),
            "g" => Ok(AccUnit::G),
            "mg" => Ok(AccUnit::MilliG),
            _ => Err(FormatError::InvalidValue {
                value: s.to_string(),
                message: "unknown accelerometer unit; expected m/s^2, g or mg".into(),
            }),
        }
    }
}

/// One of the file's axes, possibly negated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignedAxis {
    /// 0, 1, 2 for x, y, z.
    pub index: usize,
    pub negative: bool,
}

impl SignedAxis {
    /// `−y` and the like (the minus sign of prose; [`Axes`] also reads `-`).
    pub fn name(self) -> String {
        let sign = if self.negative { "−" } else { "" };
        format!("{sign}{}", ["x", "y", "z"][self.index])
    }

    fn of(self, v: [f64; 3]) -> f64 {
        if self.negative {
            -v[self.index]
        } else {
            v[self.index]
        }
    }
}

/// The body's x, y, z as the file's axes (`--axes -y,x,z` for a sensor turned by 90° about
/// z on the ski), the same for the gyro, the accelerometer and the magnetometer. Only
/// rotations: a mirrored assignment would make the body's frame left-handed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Axes(pub [SignedAxis; 3]);

impl Default for Axes {
    fn default() -> Self {
        Axes([0, 1, 2].map(|index| SignedAxis {
            index,
            negative: false,
        }))
    }
}

impl Axes {
    /// A reading in the file's axes, in the body's.
    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        self.0.map(|a| a.of(v))
    }

    /// The body's axes as the file's when these are read with `self` and then `later`.
    pub fn then(&self, later: &Axes) -> Axes {
        Axes(later.0.map(|a| {
            let inner = self.0[a.index];
            SignedAxis {
                index: inner.index,
                negative: inner.negative != a.negative,
            }
        }))
    }

    /// The 24 rotations among the axes, `x,y,z` first.
    pub fn rotations() -> impl Iterator<Item = Axes> {
        const PERMUTATIONS: [[usize; 3]; 6] = [
            [0, 1, 2],
            [1, 2, 0],
            [2, 0, 1],
            [0, 2, 1],
            [2, 1, 0],
            [1, 0, 2],
        ];
        PERMUTATIONS.into_iter().flat_map(|p| {
            (0..8u8).filter_map(move |signs| {
                let axes = [0, 1, 2].map(|i| SignedAxis {
                    index: p[i],
                    negative: signs >> i & 1 == 1,
                });
                is_rotation(&axes).then_some(Axes(axes))
            })
        })
    }

    /// The spelling `--axes` accepts: `-y,x,z`.
    pub fn name(&self) -> String {
        self.0.map(|a| a.name().replace('−', "-")).join(",")
    }
}

impl FromStr for Axes {
    type Err = FormatError;
    fn from_str(s: &str) -> Result<Self, FormatError> {
        let invalid = |why: &str| FormatError::InvalidValue {
            value: s.to_string(),
            message: format!(
                "{why}; expected the body's x, y, z as the file's axes, each once, signed where \
                 reversed: `x,y,z`, or `-y,x,z` for a sensor turned by 90° about z"
            ),
        };
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if parts.len() != 3 {
            return Err(invalid("not three axes"));
        }
        let mut axes = [SignedAxis {
            index: 0,
            negative: false,
        }; 3];
        for (slot, part) in axes.iter_mut().zip(&parts) {
            let (negative, name) = match part.strip_prefix(['-', '−']) {
                Some(rest) => (true, rest),
                None => (false, *part),
            };
            let index = match name {
                "x" => 0,
                "y" => 1,
                "z" => 2,
                _ => return Err(invalid(&format!("`{part}` is not an axis"))),
            };
            *slot = SignedAxis { index, negative };
        }
        let mut seen = [false; 3];
        for a in &axes {
            if std::mem::replace(&mut seen[a.index], true) {
                return Err(invalid("an axis named twice"));
            }
        }
        if !is_rotation(&axes) {
            return Err(invalid(
                "a mirror, not a rotation (negate one axis more or one less)",
            ));
        }
        Ok(Axes(axes))
    }
}

/// Whether a signed permutation of the axes (each once) is a rotation: its determinant, the
/// permutation's parity times the signs, is +1.
fn is_rotation(axes: &[SignedAxis; 3]) -> bool {
    let [a, b, c] = axes.map(|a| a.index);
    let even = [(0, 1, 2), (1, 2, 0), (2, 0, 1)].contains(&(a, b, c));
    let flips = axes.iter().filter(|a| a.negative).count();
    even == (flips % 2 == 0)
}

/// How a recording file's columns are read: their units, and the body's axes among them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Units {
    pub gyro: GyroUnit,
    pub acc: AccUnit,
    pub mag: MagUnit,
    pub axes: Axes,
}
