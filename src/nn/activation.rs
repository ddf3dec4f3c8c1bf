//! Hidden-layer activations, applied in place and differentiated from their outputs (so the
//! backward pass needs only the layer outputs kept by the forward pass).

use super::scalar::Real;

/// A hidden-layer nonlinearity. The output layer is always linear.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// `tanh` (for `f32` the fast approximation of [`super::scalar::fast_tanh`]).
    Tanh,
    /// `max(0, x)`.
    Relu,
    /// `ln(1 + eˣ)`, computed stably.
    Softplus,
}

impl Activation {
    /// The name used in checkpoints (`tanh`, `relu`, `softplus`).
    pub fn name(self) -> &'static str {
        match self {
            Activation::Tanh => "tanh",
            Activation::Relu => "relu",
            Activation::Softplus => "softplus",
        }
    }

    /// Applies the activation to every element.
    pub fn apply<T: Real>(self, values: &mut [T]) {
        match self {
            Activation::Tanh => T::tanh_in_place(values),
            Activation::Relu => {
                // A select, not a branch (NaN stays NaN: the comparison is false).
                for v in values.iter_mut() {
                    *v = if *v < T::zero() { T::zero() } else { *v };
                }
            }
            Activation::Softplus => {
                for v in values.iter_mut() {
                    // ln(1 + eˣ) = max(x, 0) + ln(1 + e^{−|x|})
                    let x = *v;
                    *v = x.max(T::zero()) + (-x.abs()).exp().ln_1p();
                }
            }
        }
    }

    /// The derivative at the pre-activation, written in terms of the output `y`:
    /// tanh → `1 − y²`, relu → `1` if `y > 0` else `0`, softplus → `1 − e^{−y}` (the logistic
    /// function of the input).
    #[inline]
    pub fn derivative_from_output<T: Real>(self, y: T) -> T {
        match self {
            Activation::Tanh => T::one() - y * y,
            Activation::Relu => {
                if y > T::zero() {
                    T::one()
                } else {
                    T::zero()
                }
            }
            Activation::Softplus => T::one() - (-y).exp(),
        }
    }
}

impl std::str::FromStr for Activation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tanh" => Ok(Activation::Tanh),
            "relu" => Ok(Activation::Relu),
            "softplus" => Ok(Activation::Softplus),
            other => Err(format!(
                "unknown activation {other:?} (expected tanh, relu or softplus)"
            )),
        }
    }
}
