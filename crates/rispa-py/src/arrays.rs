//! `Trajectory.from_arrays` and `write_trajectory`: numpy arrays → the
//! library's `TrajectoryArrays` (which checks them and fills the state).

use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use rispa_core::trajectory::{Event, EventKind};
use rispa_mcap::Invocation;
use rispa_mcap::TrajectoryFile;
use rispa_ops::arrays::{Rows, TrajectoryArrays};

use crate::convert::{self, float_array, optional_number, shape_text, type_name};
use crate::errors::{guarded, input, Result};
use crate::ring::ring_spec;

/// The optional keyword arguments of `Trajectory.from_arrays` and
/// `write_trajectory`, in the order the signatures show them.
const OPTIONAL: [&str; 9] = [
    "occlusion",
    "displacement_mm",
    "velocity_mm_s",
    "reference_displacement_mm",
    "clamped",
    "events",
    "rate_hz",
    "params",
    "seed",
];

/// The arguments of `Trajectory.from_arrays`: the three arrays it needs and
/// the optional keywords (each one of [`OPTIONAL`]; None is as left out).
pub struct ArrayArgs<'a, 'py> {
    pub time_secs: &'a Bound<'py, PyAny>,
    pub reference_occlusion: &'a Bound<'py, PyAny>,
    pub pressure_kpa: &'a Bound<'py, PyAny>,
    pub keywords: Option<&'a Bound<'py, PyDict>>,
}

impl<'py> ArrayArgs<'_, 'py> {
    /// The optional keyword `name`, None if it was not given (or was None).
    fn get(&self, name: &str) -> Option<Bound<'py, PyAny>> {
        let value = self.keywords?.get_item(name).ok().flatten();
        value.filter(|v| !v.is_none())
    }
}

/// A 2-D float argument as rows (its shape is checked by the library).
fn rows(name: &str, obj: &Bound<'_, PyAny>) -> Result<Rows> {
    let array = float_array(name, obj)?;
    match array.shape.as_slice() {
        [_, _] => Ok(array.rows()),
        [] | [_] => Err(input(format!(
            "{name}: expected a 2-D array (one row per sample, one column per SPA), got shape {}",
            array.shape_text()
        ))),
        _ => Err(input(format!(
            "{name}: expected a 2-D array, got shape {}",
            array.shape_text()
        ))),
    }
}

fn optional_rows(name: &str, obj: Option<&Bound<'_, PyAny>>) -> Result<Option<Rows>> {
    obj.filter(|o| !o.is_none())
        .map(|o| rows(name, o))
        .transpose()
}

/// Builds the trajectory file the arrays describe (see `Trajectory.from_arrays`).
pub fn from_arrays(py: Python<'_>, args: ArrayArgs<'_, '_>, call: &str) -> Result<TrajectoryFile> {
    if let Some(keywords) = args.keywords {
        convert::check_keywords(&OPTIONAL, &format!("{call}()"), keywords)?;
    }
    let times = float_array("time_secs", args.time_secs)?;
    if times.ndim() != 1 {
        return Err(input(format!(
            "time_secs: expected a non-empty 1-D array of times (s), got shape {}",
            times.shape_text()
        )));
    }
    let reference_occlusion = rows("reference_occlusion", args.reference_occlusion)?;
    let n = reference_occlusion.first().map_or(0, Vec::len);
    let shape = [reference_occlusion.len(), n];
    let arrays = TrajectoryArrays {
        time_secs: times.data,
        reference_occlusion,
        pressure_kpa: rows("pressure_kpa", args.pressure_kpa)?,
        occlusion: optional_rows("occlusion", args.get("occlusion").as_ref())?,
        displacement_mm: optional_rows("displacement_mm", args.get("displacement_mm").as_ref())?,
        velocity_mm_s: optional_rows("velocity_mm_s", args.get("velocity_mm_s").as_ref())?,
        reference_displacement_mm: optional_rows(
            "reference_displacement_mm",
            args.get("reference_displacement_mm").as_ref(),
        )?,
        clamped: args
            .get("clamped")
            .map(|c| bool_rows("clamped", &c, shape))
            .transpose()?,
        events: args.get("events").map(|e| events_arg(&e)).transpose()?,
        rate_hz: optional_number("rate_hz", args.get("rate_hz").as_ref())?,
    };
    let (spec, _) = ring_spec(None, args.get("params").as_ref(), args.get("seed").as_ref())?;
    let invocation = Invocation::python(call);
    py.detach(|| guarded(|| Ok(arrays.build(&spec, invocation)?)))
}

fn bool_rows(name: &str, obj: &Bound<'_, PyAny>, shape: [usize; 2]) -> Result<Vec<Vec<bool>>> {
    let py = obj.py();
    let numpy = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", numpy.getattr("bool_")?)?;
    let array = numpy
        .call_method("asarray", (obj,), Some(&kwargs))
        .map_err(|err| {
            input(format!(
                "{name}: expected an array of booleans ({})",
                err.value(py)
            ))
        })?;
    let array = array
        .downcast_into::<PyArrayDyn<bool>>()
        .map_err(|_| input(format!("{name}: expected an array of booleans")))?;
    let readonly = array.readonly();
    let view = readonly.as_array();
    if view.shape() != shape {
        return Err(input(format!(
            "{name}: expected shape {} (one row per sample, one column per SPA), got shape {}",
            shape_text(&shape),
            shape_text(view.shape())
        )));
    }
    let flat: Vec<bool> = view.iter().copied().collect();
    Ok(flat.chunks(shape[1]).map(<[bool]>::to_vec).collect())
}

fn events_arg(obj: &Bound<'_, PyAny>) -> Result<Vec<Event>> {
    let mut events = Vec::new();
    let items = obj.try_iter().map_err(|_| {
        input(format!(
            "events: expected a list of dicts, got {}",
            type_name(obj)
        ))
    })?;
    for (index, item) in items.enumerate() {
        let item = item?;
        let name = format!("events[{index}]");
        let dict = item.downcast::<PyDict>().map_err(|_| {
            input(format!(
                "{name}: expected a dict with time_secs, kind, spa, message"
            ))
        })?;
        let time_secs = match dict.get_item("time_secs")? {
            Some(t) => convert::number(&format!("{name}.time_secs"), &t)?,
            None => return Err(input(format!("{name}: missing time_secs"))),
        };
        let kind_text: String = match dict.get_item("kind")? {
            Some(kind) => kind
                .downcast::<PyString>()
                .map_err(|_| input(format!("{name}.kind: expected a string")))?
                .to_cow()?
                .into_owned(),
            None => return Err(input(format!("{name}: missing kind"))),
        };
        let kind = EventKind::from_name(&kind_text).ok_or_else(|| {
            input(format!(
                "{name}.kind = {kind_text:?} is not allowed: one of start, stop, clamp, fault, vent"
            ))
        })?;
        let spa = match dict.get_item("spa")? {
            Some(spa) if !spa.is_none() => Some(convert::count(
                &format!("{name}.spa"),
                &spa,
                0,
                "(an SPA index)",
            )?),
            _ => None,
        };
        let message = match dict.get_item("message")? {
            Some(m) if !m.is_none() => m.str()?.to_cow()?.into_owned(),
            _ => kind_text.clone(),
        };
        events.push(Event {
            time_secs,
            kind,
            spa,
            message,
        });
    }
    Ok(events)
}
