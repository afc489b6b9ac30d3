//! NI scaling properties (`NI_Number_Of_Scales`, `NI_Scale[n]_...`), as
//! LabVIEW and DAQmx write them and as npTDMS 1.13 applies them.
//!
//! Supported scale types: `Linear` (y = slope·x + intercept), `Polynomial`
//! (y = Σ c_i x^i, Horner), `Table` (piecewise linear, clamped at the ends
//! like `numpy.interp`), `Add`, `Subtract` (right − left, as npTDMS and
//! NI's Excel importer do), `AdvancedAPI` (identity) and DAQmx scalers (a
//! scale with no `Scale_Type` takes DAQmx scaler data of the same index).
//! The last scale is the output. RTD, Strain, Thermistor and Thermocouple
//! scales are not supported: reading such a channel is an error.
//! `NI_Scaling_Status = "scaled"` means the stored data is already scaled.

use super::value::{Properties, PropertyValue};

/// Input source value meaning "the channel's raw data".
const RAW_INPUT: i64 = 0xFFFF_FFFF;

/// Where a scale takes its input from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Input {
    /// The channel's raw data.
    Raw,
    /// The output of scale `n`.
    Scale(usize),
}

/// One NI scale.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Scale {
    /// DAQmx scaler data with this scale id.
    Daqmx(u32),
    Linear {
        slope: f64,
        intercept: f64,
        input: Input,
    },
    Polynomial {
        coefficients: Vec<f64>,
        input: Input,
    },
    Table {
        x: Vec<f64>,
        y: Vec<f64>,
        input: Input,
    },
    Add {
        left: Input,
        right: Input,
    },
    Subtract {
        left: Input,
        right: Input,
    },
    Identity {
        input: Input,
    },
}

/// A chain of scales; the last one gives the channel's values.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Scaling {
    scales: Vec<Scale>,
}

/// The scaling of a channel: its own NI scaling properties, else its
/// group's, else the file's (npTDMS's order). `Ok(None)`: no scaling.
pub(crate) fn find(
    channel: &Properties,
    group: Option<&Properties>,
    root: Option<&Properties>,
) -> Result<Option<Scaling>, String> {
    for p in [Some(channel), group, root].into_iter().flatten() {
        if let Some(s) = from_properties(p)? {
            return Ok(Some(s));
        }
    }
    Ok(None)
}

fn number_of_scales(p: &Properties) -> Result<Option<usize>, String> {
    if let Some(v) = p.get("NI_Number_Of_Scales") {
        return match v.as_i64() {
            Some(n) if (0..=10_000).contains(&n) => Ok(Some(n as usize)),
            _ => Err(format!(
                "NI_Number_Of_Scales is {v}; expected a count from 0 to 10000"
            )),
        };
    }
    let max = p
        .iter()
        .filter_map(|(k, _)| {
            k.strip_prefix("NI_Scale[")
                .and_then(|r| r.strip_suffix("]_Scale_Type"))
                .and_then(|n| n.parse::<usize>().ok())
        })
        .filter(|&n| n < 10_000)
        .max();
    Ok(max.map(|m| m + 1))
}

fn from_properties(p: &Properties) -> Result<Option<Scaling>, String> {
    let Some(n) = number_of_scales(p)? else {
        return Ok(None);
    };
    if n == 0 {
        return Ok(None);
    }
    if p.get("NI_Scaling_Status").and_then(PropertyValue::as_str) == Some("scaled") {
        return Ok(None);
    }
    let num = |key: String| -> Result<f64, String> {
        match p.get(&key) {
            Some(v) => v
                .as_f64()
                .ok_or_else(|| format!("scaling property {key} is {v}; expected a number")),
            None => Err(format!("scaling property {key} is missing")),
        }
    };
    let input = |key: String, default: bool| -> Result<Input, String> {
        let v = match p.get(&key) {
            Some(v) => v,
            None if default => return Ok(Input::Raw),
            None => return Err(format!("scaling property {key} is missing")),
        };
        match v.as_i64() {
            Some(RAW_INPUT) | Some(-1) => Ok(Input::Raw),
            Some(i) if (0..n as i64).contains(&i) => Ok(Input::Scale(i as usize)),
            _ => Err(format!(
                "scaling property {key} is {v}; expected a scale index below {n} or 4294967295 (raw data)"
            )),
        }
    };
    let mut scales = Vec::with_capacity(n);
    for i in 0..n {
        let pre = format!("NI_Scale[{i}]");
        let kind = match p.get(&format!("{pre}_Scale_Type")) {
            None => {
                scales.push(Scale::Daqmx(i as u32));
                continue;
            }
            Some(v) => v.to_string(),
        };
        let scale = match kind.as_str() {
            "Linear" => Scale::Linear {
                slope: num(format!("{pre}_Linear_Slope"))?,
                intercept: num(format!("{pre}_Linear_Y_Intercept"))?,
                input: input(format!("{pre}_Linear_Input_Source"), true)?,
            },
            "Polynomial" => {
                let size = match p.get(&format!("{pre}_Polynomial_Coefficients_Size")) {
                    None => 4,
                    Some(v) => match v.as_i64() {
                        Some(s) if (0..=1000).contains(&s) => s as usize,
                        _ => {
                            return Err(format!(
                                "scaling property {pre}_Polynomial_Coefficients_Size is {v}; expected 0..1000"
                            ));
                        }
                    },
                };
                let mut coefficients = Vec::with_capacity(size);
                for j in 0..size {
                    coefficients.push(num(format!("{pre}_Polynomial_Coefficients[{j}]"))?);
                }
                Scale::Polynomial {
                    coefficients,
                    input: input(format!("{pre}_Polynomial_Input_Source"), true)?,
                }
            }
            "Table" => {
                let count = |key: String| -> Result<usize, String> {
                    match p.get(&key).and_then(PropertyValue::as_i64) {
                        Some(s) if (1..=100_000).contains(&s) => Ok(s as usize),
                        _ => Err(format!(
                            "scaling property {key} is missing or not a count from 1 to 100000"
                        )),
                    }
                };
                let nx = count(format!("{pre}_Table_Pre_Scaled_Values_Size"))?;
                let ny = count(format!("{pre}_Table_Scaled_Values_Size"))?;
                if nx != ny {
                    return Err(format!(
                        "{pre}: table has {nx} pre-scaled values but {ny} scaled values"
                    ));
                }
                let mut x = Vec::with_capacity(nx);
                let mut y = Vec::with_capacity(nx);
                for j in 0..nx {
                    x.push(num(format!("{pre}_Table_Pre_Scaled_Values[{j}]"))?);
                    y.push(num(format!("{pre}_Table_Scaled_Values[{j}]"))?);
                }
                let increasing = |x: &[f64]| x.windows(2).all(|w| w[1] > w[0]);
                if !increasing(&x) {
                    x.reverse();
                    y.reverse();
                    if !increasing(&x) {
                        return Err(format!(
                            "{pre}: table pre-scaled values must be strictly increasing or decreasing"
                        ));
                    }
                }
                Scale::Table {
                    x,
                    y,
                    input: input(format!("{pre}_Table_Input_Source"), true)?,
                }
            }
            "Add" => Scale::Add {
                left: input(format!("{pre}_Add_Left_Operand_Input_Source"), false)?,
                right: input(format!("{pre}_Add_Right_Operand_Input_Source"), false)?,
            },
            "Subtract" => Scale::Subtract {
                left: input(format!("{pre}_Subtract_Left_Operand_Input_Source"), false)?,
                right: input(format!("{pre}_Subtract_Right_Operand_Input_Source"), false)?,
            },
            "AdvancedAPI" => Scale::Identity {
                input: input(format!("{pre}_AdvancedAPI_Input_Source"), true)?,
            },
            other => {
                return Err(format!(
                    "{pre}_Scale_Type is `{other}`, which rotordaq does not support (supported: \
                     Linear, Polynomial, Table, Add, Subtract, AdvancedAPI, DAQmx scalers)"
                ));
            }
        };
        scales.push(scale);
    }
    Ok(Some(Scaling { scales }))
}

/// A data source for scaling: `None` = the channel's raw data, `Some(id)` =
/// DAQmx scaler `id`.
pub(crate) type Stream = Option<u32>;

/// Reads one stream's values for the current block into the slice.
pub(crate) type Fetch<'a> = dyn FnMut(Stream, &mut [f64]) -> Result<(), String> + 'a;

impl Scaling {
    /// Evaluates the final scale into `dst`; `fetch` reads the current block
    /// of one stream. Allocates only for Add/Subtract.
    pub(crate) fn eval(&self, fetch: &mut Fetch, dst: &mut [f64]) -> Result<(), String> {
        self.eval_input(Input::Scale(self.scales.len() - 1), fetch, dst, 0)
    }

    fn eval_input(
        &self,
        input: Input,
        fetch: &mut Fetch,
        dst: &mut [f64],
        depth: usize,
    ) -> Result<(), String> {
        if depth > self.scales.len() {
            return Err("NI scaling input sources form a cycle".into());
        }
        let i = match input {
            Input::Raw => return fetch(None, dst),
            Input::Scale(i) => i,
        };
        let d = depth + 1;
        match &self.scales[i] {
            Scale::Daqmx(id) => fetch(Some(*id), dst)?,
            Scale::Linear {
                slope,
                intercept,
                input,
            } => {
                self.eval_input(*input, fetch, dst, d)?;
                for x in dst.iter_mut() {
                    *x = *x * slope + intercept;
                }
            }
            Scale::Polynomial {
                coefficients,
                input,
            } => {
                self.eval_input(*input, fetch, dst, d)?;
                for x in dst.iter_mut() {
                    // numpy.polynomial.polynomial.polyval's Horner order.
                    let mut acc = coefficients.last().copied().unwrap_or(0.0);
                    for c in coefficients.iter().rev().skip(1) {
                        acc = c + acc * *x;
                    }
                    *x = acc;
                }
            }
            Scale::Table {
                x: xs,
                y: ys,
                input,
            } => {
                self.eval_input(*input, fetch, dst, d)?;
                for x in dst.iter_mut() {
                    *x = interp(*x, xs, ys);
                }
            }
            Scale::Add { left, right } | Scale::Subtract { left, right } => {
                let mut l = vec![0.0; dst.len()];
                self.eval_input(*left, fetch, &mut l, d)?;
                self.eval_input(*right, fetch, dst, d)?;
                let add = matches!(self.scales[i], Scale::Add { .. });
                for (a, b) in dst.iter_mut().zip(&l) {
                    if add {
                        *a += b;
                    } else {
                        *a -= b;
                    }
                }
            }
            Scale::Identity { input } => self.eval_input(*input, fetch, dst, d)?,
        }
        Ok(())
    }
}

/// Piecewise-linear interpolation clamped at the ends (`numpy.interp`).
fn interp(x: f64, xs: &[f64], ys: &[f64]) -> f64 {
    let n = xs.len();
    if x.is_nan() {
        return x;
    }
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    let j = xs.partition_point(|&v| v <= x) - 1;
    let slope = (ys[j + 1] - ys[j]) / (xs[j + 1] - xs[j]);
    slope * (x - xs[j]) + ys[j]
}
