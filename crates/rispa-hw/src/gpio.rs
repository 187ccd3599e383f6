//! Digital outputs (selector valves, mux reset lines): [`DigitalOutput`], on
//! an expander pin ([`ExpanderPin`]) or on any embedded-hal output pin
//! ([`HalOutput`], e.g. a Linux gpio-cdev line).
//!
//! Outputs are *asserted* or *released*; whether asserted is a high or a
//! low pin is the output's `active_low`, so that the code says what it means
//! (selector on vacuum, mux in reset) and the wiring stays in the configuration.

use std::sync::{Arc, Mutex};

use embedded_hal::i2c::I2c;

use crate::drivers::expander::Expander;
use crate::drivers::Routed;
use crate::error::{Error, Result};

/// One digital output.
pub trait DigitalOutput: Send {
    /// Asserts (`true`) or releases (`false`) the output.
    ///
    /// # Errors
    /// When the pin cannot be driven.
    fn set_asserted(&mut self, asserted: bool) -> Result<()>;

    /// What and where it is, for messages (`expander io pin 3`).
    fn describe(&self) -> String;
}

impl<T: DigitalOutput + ?Sized> DigitalOutput for Box<T> {
    fn set_asserted(&mut self, asserted: bool) -> Result<()> {
        (**self).set_asserted(asserted)
    }
    fn describe(&self) -> String {
        (**self).describe()
    }
}

/// An expander shared by the outputs on its pins (possibly behind a mux port).
pub type SharedExpander<I> = Arc<Mutex<Routed<I, Expander<I>>>>;

/// One pin of a shared expander.
pub struct ExpanderPin<I> {
    expander: SharedExpander<I>,
    name: String,
    pin: u8,
    active_low: bool,
}

impl<I> ExpanderPin<I> {
    /// Pin `pin` of `expander` (called `name` in messages).
    pub fn new(
        expander: SharedExpander<I>,
        name: impl Into<String>,
        pin: u8,
        active_low: bool,
    ) -> Self {
        Self {
            expander,
            name: name.into(),
            pin,
            active_low,
        }
    }
}

impl<I: I2c + Send> DigitalOutput for ExpanderPin<I> {
    fn set_asserted(&mut self, asserted: bool) -> Result<()> {
        let high = asserted != self.active_low;
        let pin = self.pin;
        let mut expander = self
            .expander
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        expander.with(|e| e.set_pin(pin, high))
    }

    fn describe(&self) -> String {
        format!(
            "expander {} pin {}{}",
            self.name,
            self.pin,
            if self.active_low { " (active low)" } else { "" }
        )
    }
}

/// Any embedded-hal output pin as a [`DigitalOutput`].
pub struct HalOutput<P> {
    pin: P,
    name: String,
    active_low: bool,
}

impl<P> HalOutput<P> {
    /// `pin`, called `name` in messages.
    pub fn new(pin: P, name: impl Into<String>, active_low: bool) -> Self {
        Self {
            pin,
            name: name.into(),
            active_low,
        }
    }
}

impl<P: embedded_hal::digital::OutputPin + Send> DigitalOutput for HalOutput<P> {
    fn set_asserted(&mut self, asserted: bool) -> Result<()> {
        let high = asserted != self.active_low;
        let result = if high {
            self.pin.set_high()
        } else {
            self.pin.set_low()
        };
        result.map_err(|e| Error::Device {
            what: "GPIO line",
            path: self.name.clone(),
            message: format!("{:?}", embedded_hal::digital::Error::kind(&e)),
        })
    }

    fn describe(&self) -> String {
        format!(
            "{}{}",
            self.name,
            if self.active_low { " (active low)" } else { "" }
        )
    }
}

/// An output shared by several users (a mux's reset line, used by every route through it).
pub type SharedOutput = Arc<Mutex<Box<dyn DigitalOutput>>>;
