//! Θ, the adaptive consequent parameters of the fuzzy friction model, as a bounded array.

use core::fmt;

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeSeq;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Capacity of [`Theta`]: the paper uses M = 5 rules (Eq. 58), so Θ = [b¹, …, b⁵]ᵀ (Eq. 16);
/// 16 leaves room for finer rule bases without allocation and keeps the telemetry frame
/// under 256 bytes.
pub const THETA_CAPACITY: usize = 16;

/// Θ = [Θ₁, …, Θ_M]ᵀ (Eq. 16) with M ≤ [`THETA_CAPACITY`], stored inline (no allocation).
///
/// On the wire it is a postcard *sequence*: a varint length M followed by M little-endian f64,
/// exactly like a `Vec<f64>`, so any postcard decoder reads it; decoding rejects M > 16.
#[derive(Clone, Copy)]
pub struct Theta {
    len: u8,
    values: [f64; THETA_CAPACITY],
}

/// Θ would exceed [`THETA_CAPACITY`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("theta has {len} values, at most {THETA_CAPACITY} allowed")]
pub struct ThetaTooLong {
    /// Number of values given.
    pub len: usize,
}

impl Theta {
    /// The empty Θ (controllers without adaptive consequents send this).
    pub const EMPTY: Theta = Theta {
        len: 0,
        values: [0.0; THETA_CAPACITY],
    };

    /// Θ holding a copy of `values`.
    pub fn from_slice(values: &[f64]) -> Result<Theta, ThetaTooLong> {
        if values.len() > THETA_CAPACITY {
            return Err(ThetaTooLong { len: values.len() });
        }
        let mut t = Theta::EMPTY;
        t.values[..values.len()].copy_from_slice(values);
        t.len = values.len() as u8;
        Ok(t)
    }

    /// The M values.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..usize::from(self.len)]
    }

    /// M.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// Whether M = 0.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Default for Theta {
    fn default() -> Self {
        Theta::EMPTY
    }
}

impl PartialEq for Theta {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl fmt::Debug for Theta {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

impl Serialize for Theta {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut seq = serializer.serialize_seq(Some(self.len()))?;
        for v in self.as_slice() {
            seq.serialize_element(v)?;
        }
        seq.end()
    }
}

impl<'de> Deserialize<'de> for Theta {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct ThetaVisitor;
        impl<'de> Visitor<'de> for ThetaVisitor {
            type Value = Theta;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "a sequence of at most {THETA_CAPACITY} f64")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Theta, A::Error> {
                // Reject an oversized length before reading any element.
                if let Some(n) = seq.size_hint()
                    && n > THETA_CAPACITY
                {
                    return Err(de::Error::invalid_length(n, &self));
                }
                let mut t = Theta::EMPTY;
                while let Some(v) = seq.next_element::<f64>()? {
                    if t.len() == THETA_CAPACITY {
                        return Err(de::Error::invalid_length(THETA_CAPACITY + 1, &self));
                    }
                    t.values[t.len()] = v;
                    t.len += 1;
                }
                Ok(t)
            }
        }
        deserializer.deserialize_seq(ThetaVisitor)
    }
}
