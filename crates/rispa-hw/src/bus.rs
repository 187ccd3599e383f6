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
