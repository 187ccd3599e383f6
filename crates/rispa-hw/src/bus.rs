//! [`SharedBus`]: one I2C bus, many driver handles.

use std::sync::{Arc, Mutex, MutexGuard};

use embedded_hal::i2c::{ErrorType, I2c, Operation, SevenBitAddress};

/// A cloneable handle on one I2C bus; every clone talks to the same bus.
///
/// Each transaction holds the lock for its whole duration, so transactions
/// from different handles never interleave. It is `Send` (and `Sync`) when
/// the bus is `Send`, so a rig built on it can move to another thread or
/// into a Python object. `embedded-hal-bus` offers `RcDevice` (not `Send`)
/// and `MutexDevice` (borrows the mutex, so a rig would carry a lifetime);
/// this is the owned, `Send` variant of the latter.
///
/// A panic while the lock is held does not disable the bus: the next user
/// takes the lock over, because venting after a panic must still work.
///
/// # Examples
/// ```
/// use embedded_hal::i2c::I2c;
/// use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
/// use rispa_hw::SharedBus;
///
/// let mut mock = Mock::new(&[Transaction::write(0x70, vec![0x01]), Transaction::write(0x62, vec![0, 0])]);
/// let bus = SharedBus::new(mock.clone());
/// let (mut a, mut b) = (bus.clone(), bus.clone());
/// a.write(0x70, &[0x01])?;
/// b.write(0x62, &[0, 0])?;
/// mock.done();
/// # Ok::<(), embedded_hal::i2c::ErrorKind>(())
/// ```
#[derive(Debug)]
pub struct SharedBus<I> {
    bus: Arc<Mutex<I>>,
}

impl<I> Clone for SharedBus<I> {
    fn clone(&self) -> Self {
        Self {
            bus: Arc::clone(&self.bus),
        }
    }
}

impl<I> SharedBus<I> {
    /// Shares `bus`.
    pub fn new(bus: I) -> Self {
        Self {
            bus: Arc::new(Mutex::new(bus)),
        }
    }

    /// Locks the bus, taking it over if a previous holder panicked.
    pub fn lock(&self) -> MutexGuard<'_, I> {
        self.bus
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl<I: ErrorType> ErrorType for SharedBus<I> {
    type Error = I::Error;
}

impl<I: I2c> I2c for SharedBus<I> {
    fn read(&mut self, address: SevenBitAddress, read: &mut [u8]) -> Result<(), Self::Error> {
        self.lock().read(address, read)
    }

    fn write(&mut self, address: SevenBitAddress, write: &[u8]) -> Result<(), Self::Error> {
        self.lock().write(address, write)
    }

    fn write_read(
        &mut self,
        address: SevenBitAddress,
        write: &[u8],
        read: &mut [u8],
    ) -> Result<(), Self::Error> {
        self.lock().write_read(address, write, read)
    }

    fn transaction(
        &mut self,
        address: SevenBitAddress,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        self.lock().transaction(address, operations)
    }
}

/// Notes about the bus for the run's log (absorbed retries), drained by the rig.
#[derive(Debug, Clone, Default)]
pub struct BusNotes {
    notes: Arc<Mutex<Vec<String>>>,
}

impl BusNotes {
    /// Adds a note.
    pub fn push(&self, note: String) {
        self.notes
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push(note);
    }

    /// Takes every note written since the last call.
    pub fn take(&self) -> Vec<String> {
        std::mem::take(
            &mut *self
                .notes
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
        )
    }
}

/// Whether an I2C error is worth a retry: a NACK, a lost arbitration or a bus
/// error are glitches a second try can get past; an overrun or an unknown
/// error are not.
pub fn is_retryable(kind: embedded_hal::i2c::ErrorKind) -> bool {
    use embedded_hal::i2c::ErrorKind;
    matches!(
        kind,
        ErrorKind::NoAcknowledge(_) | ErrorKind::ArbitrationLoss | ErrorKind::Bus
    )
}

/// A bus that retries a failed transaction a bounded number of times.
///
/// Every transaction is tried up to `attempts` times, `backoff_us` apart,
/// while its error [`is_retryable`]. A failure that a retry absorbs is
/// logged (warning) and noted in [`BusNotes`], so that a run's recording
/// shows it; one that outlasts every try is returned, and the rig faults.
/// Every driver operation here is a register write or read that may be
/// repeated (a NACK at the address phase reaches no register at all).
pub struct RetryBus<I, D> {
    bus: I,
    delay: D,
    attempts: u32,
    backoff_us: u32,
    notes: BusNotes,
    /// Retries that succeeded, for statistics.
    absorbed: u64,
}

impl<I, D> RetryBus<I, D> {
    /// `bus`, each transaction tried up to `attempts` times (at least once).
    pub fn new(bus: I, delay: D, attempts: u32, backoff_us: u32, notes: BusNotes) -> Self {
        Self {
            bus,
            delay,
            attempts: attempts.max(1),
            backoff_us,
            notes,
            absorbed: 0,
        }
    }

    /// How many failed tries later retries absorbed.
    pub fn absorbed(&self) -> u64 {
        self.absorbed
    }

    /// The bus inside.
    pub fn inner(&self) -> &I {
        &self.bus
    }
}

impl<I: core::fmt::Debug, D> core::fmt::Debug for RetryBus<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RetryBus")
            .field("bus", &self.bus)
            .field("attempts", &self.attempts)
            .field("backoff_us", &self.backoff_us)
            .finish_non_exhaustive()
    }
}

impl<I: ErrorType, D> ErrorType for RetryBus<I, D> {
    type Error = I::Error;
}

impl<I: I2c, D: embedded_hal::delay::DelayNs> I2c for RetryBus<I, D> {
    fn transaction(
        &mut self,
        address: SevenBitAddress,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        use embedded_hal::i2c::Error as _;
        let mut failures: Vec<embedded_hal::i2c::ErrorKind> = Vec::new();
        loop {
            match self.bus.transaction(address, operations) {
                Ok(()) => {
                    if !failures.is_empty() {
                        self.absorbed += failures.len() as u64;
                        let note = format!(
                            "I2C {address:#04x}: {} failed tr{} ({}) absorbed by retries",
                            failures.len(),
                            if failures.len() == 1 { "y" } else { "ies" },
                            failures[0]
                        );
                        log::warn!("{note}");
                        self.notes.push(note);
                    }
                    return Ok(());
                }
                Err(e) => {
                    let kind = e.kind();
                    failures.push(kind);
                    if !is_retryable(kind) || failures.len() as u32 >= self.attempts {
                        if failures.len() > 1 {
                            log::error!(
                                "I2C {address:#04x}: {kind} after {} tries; giving up",
                                failures.len()
                            );
                        }
                        return Err(e);
                    }
                    self.delay.delay_us(self.backoff_us);
                }
            }
        }
    }
}
