//! Register-level simulators of the rig's chips.
//!
//! Each implements what the drivers rely on and what the datasheets say
//! about it (the facts are those cited in the drivers' module docs):
//! registers and their reset values, the auto-incrementing register
//! pointer, conversion and EEPROM-write timing against the simulated clock,
//! and the status bits (the ADS1115's OS, the VCNL4010's `prox_data_rdy`,
//! the MCP4725's RDY/BSY and POR), including the behaviours that make
//! samples stale: an ADS1115 ignores a trigger while it converts, a
//! VCNL4010 keeps `prox_data_rdy` until its result is read.

use super::Analog;

/// A transaction the device does not acknowledge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nack;

/// What a device's analog side is wired to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Wire {
    /// Not connected (reads 0 V, drives nothing).
    None,
    /// Channel `channel`'s signal `signal`, through a volts ↔ pascals map.
    Channel {
        /// The channel.
        channel: usize,
        /// Which signal.
        signal: Signal,
        /// Volts (ADC input) or codes (DAC) → pascals.
        map: crate::linear::LinearMap,
    },
}

/// The analog signals of a channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// Bipolar valve: the set-point (DAC) and the monitor (ADC).
    Bipolar,
    /// The vacuum regulator's set-point (DAC) and monitor (ADC).
    Vacuum,
    /// The pressure regulator's set-point (DAC) and monitor (ADC).
    Pressure,
    /// The SPA's own pressure transducer (ADC).
    Spa,
}

/// Simulated Vishay VCNL4010.
#[derive(Debug, Clone)]
pub struct SimVcnl4010 {
    /// The channel whose plant it watches.
    pub channel: usize,
    registers: [u8; 16],
    pointer: u8,
    measuring_until_ns: Option<u64>,
    measurement_ns: u64,
    /// Fault: `prox_data_rdy` reads 1 whatever happens.
    pub stuck_ready: bool,
    /// Fault: the product ID register reads this instead of 0x21.
    pub product_id: u8,
    /// Fault: no measurement ever ends (`prox_data_rdy` stays 0).
    pub never_ready: bool,
    /// The LED current code at which the plant's sensor law holds (the
    /// configuration's): counts scale with the current the chip runs at.
    pub nominal_led_code: u8,
    /// Power-on resets so far.
    pub resets: u32,
}

const VCNL_COMMAND: usize = 0x0;
const VCNL_RDY: u8 = 0x20;
const VCNL_OD: u8 = 0x08;

impl SimVcnl4010 {
    /// At power-up: command 0x80 (config_lock reads 1), ID 0x21, LED current 2
    /// (20 mA); its counts are the plant's at LED code `nominal_led_code`.
    pub fn new(channel: usize, measurement_ns: u64, nominal_led_code: u8) -> Self {
        Self {
            channel,
            registers: Self::power_up_registers(),
            pointer: 0,
            measuring_until_ns: None,
            measurement_ns,
            stuck_ready: false,
            product_id: 0x21,
            never_ready: false,
            nominal_led_code,
            resets: 0,
        }
    }

    fn power_up_registers() -> [u8; 16] {
        let mut registers = [0u8; 16];
        registers[VCNL_COMMAND] = 0x80;
        registers[0x1] = 0x21;
        registers[0x3] = 0x02;
        registers
    }

    /// A power-on reset (a supply dip): every register back to its power-up
    /// value, a running measurement lost, the result cleared.
    pub fn power_on_reset(&mut self) {
        self.registers = Self::power_up_registers();
        self.pointer = 0;
        self.measuring_until_ns = None;
        self.resets += 1;
    }

    /// The counts at the current LED current: the plant's, scaled by the
    /// current over the nominal one (the emitted light, and so the
    /// reflection, is proportional to it).
    fn scaled(&self, counts: u32) -> u16 {
        let code = f64::from(self.registers[0x3] & 0x3F);
        let nominal = f64::from(self.nominal_led_code.max(1));
        let scaled = (f64::from(counts) * code / nominal).round();
        scaled.clamp(0.0, f64::from(u16::MAX)) as u16
    }

    fn update(&mut self, now_ns: u64, analog: &mut Analog) -> Result<(), Nack> {
        if let Some(until) = self.measuring_until_ns {
            if now_ns >= until && !self.never_ready {
                self.measuring_until_ns = None;
                // A dropped-out sensor stops answering at all.
                let counts = analog.counts(self.channel, now_ns).ok_or(Nack)?;
                let [high, low] = self.scaled(counts).to_be_bytes();
                self.registers[0x7] = high;
                self.registers[0x8] = low;
                self.registers[VCNL_COMMAND] = (self.registers[VCNL_COMMAND] & !VCNL_OD) | VCNL_RDY;
            }
        }
        if analog.counts_dropped(self.channel) {
            return Err(Nack);
        }
        Ok(())
    }

    /// A write: the register pointer, then values at auto-incrementing registers.
    pub fn write(&mut self, now_ns: u64, bytes: &[u8], analog: &mut Analog) -> Result<(), Nack> {
        self.update(now_ns, analog)?;
        let Some((&reg, values)) = bytes.split_first() else {
            return Ok(());
        };
        if !(0x80..=0x8F).contains(&reg) {
            return Err(Nack);
        }
        self.pointer = reg & 0x0F;
        for &value in values {
            let r = usize::from(self.pointer);
            match r {
                VCNL_COMMAND => {
                    // Bits 7:5 are read-only; prox_od starts a measurement unless one runs.
                    let old = self.registers[r];
                    self.registers[r] = (old & 0xE0) | (value & 0x1F);
                    if value & VCNL_OD != 0 && self.measuring_until_ns.is_none() {
                        self.measuring_until_ns = Some(now_ns + self.measurement_ns);
                    }
                    if value & VCNL_OD == 0 && self.measuring_until_ns.is_some() {
                        // Writing 0 does not abort a running measurement.
                        self.registers[r] |= VCNL_OD;
                    }
                }
                0x1 | 0x5 | 0x6 | 0x7 | 0x8 => {} // read only
                0x3 => self.registers[r] = value & 0x3F,
                _ => self.registers[r] = value,
            }
            self.pointer = (self.pointer + 1) & 0x0F;
        }
        Ok(())
    }

    /// A read from the register pointer on, auto-incrementing; reading a result clears `prox_data_rdy`.
    pub fn read(&mut self, now_ns: u64, buf: &mut [u8], analog: &mut Analog) -> Result<(), Nack> {
        self.update(now_ns, analog)?;
        for b in buf.iter_mut() {
            let r = usize::from(self.pointer);
            *b = match r {
                0x1 => self.product_id,
                VCNL_COMMAND if self.stuck_ready => self.registers[r] | VCNL_RDY,
                _ => self.registers[r],
            };
            if r == 0x7 || r == 0x8 {
                self.registers[VCNL_COMMAND] &= !VCNL_RDY;
            }
            self.pointer = (self.pointer + 1) & 0x0F;
        }
        Ok(())
    }

    /// The LED current register (bits 5:0, ×10 mA).
    pub fn led_current_code(&self) -> u8 {
        self.registers[0x3]
    }
}

/// Simulated Microchip MCP4725.
#[derive(Debug, Clone)]
pub struct SimMcp4725 {
    /// What its output drives.
    pub wire: Wire,
    /// The DAC register's code.
    pub code: u16,
    /// The DAC register's power-down bits.
    pub power_down: u8,
    /// The EEPROM's code.
    pub eeprom_code: u16,
    /// The EEPROM's power-down bits.
    pub eeprom_power_down: u8,
    eeprom_busy_until_ns: Option<u64>,
    eeprom_pending: Option<(u16, u8)>,
    eeprom_write_ns: u64,
    /// EEPROM writes done (the datasheet's endurance is about a million).
    pub eeprom_writes: u64,
    /// The supply relative to the nominal one in the configuration (1.0 = exact):
    /// the output is code / 4096 · VDD, so a 5 % low supply scales every set-point.
    pub supply_ratio: f64,
}

impl SimMcp4725 {
    /// At power-up the DAC register loads the EEPROM (`eeprom_code`, output on).
    pub fn new(wire: Wire, eeprom_code: u16, eeprom_write_ns: u64) -> Self {
        Self {
            wire,
            code: eeprom_code,
            power_down: 0,
            eeprom_code,
            eeprom_power_down: 0,
            eeprom_busy_until_ns: None,
            eeprom_pending: None,
            eeprom_write_ns,
            eeprom_writes: 0,
            supply_ratio: 1.0,
        }
    }

    fn update(&mut self, now_ns: u64) {
        if let Some(until) = self.eeprom_busy_until_ns {
            if now_ns >= until {
                self.eeprom_busy_until_ns = None;
                if let Some((code, pd)) = self.eeprom_pending.take() {
                    self.eeprom_code = code;
                    self.eeprom_power_down = pd;
                    self.eeprom_writes += 1;
                }
            }
        }
    }

    /// The pressure its output commands (Pa), or `None` when unwired.
    pub fn output_pa(&self) -> Option<(usize, Signal, f64)> {
        match self.wire {
            Wire::None => None,
            Wire::Channel {
                channel,
                signal,
                map,
            } => {
                // Power-down pulls the output to ground: code 0's pressure.
                let effective = if self.power_down == 0 {
                    f64::from(self.code) * self.supply_ratio
                } else {
                    0.0
                };
                Some((channel, signal, map.apply(effective)))
            }
        }
    }

    /// A write: fast mode (C2 C1 = 00, two bytes per update, repeatable), write
    /// DAC register (010) or DAC and EEPROM (011), three bytes each. Returns
    /// whether the output changed. During an EEPROM write every write is ignored.
    pub fn write(&mut self, now_ns: u64, bytes: &[u8]) -> Result<bool, Nack> {
        self.update(now_ns);
        if self.eeprom_busy_until_ns.is_some() {
            return Ok(false);
        }
        let before = (self.code, self.power_down);
        let mut rest = bytes;
        while let Some(&first) = rest.first() {
            if first & 0xC0 == 0 {
                let Some(&low) = rest.get(1) else { break };
                self.power_down = (first >> 4) & 0x3;
                self.code = (u16::from(first & 0x0F) << 8) | u16::from(low);
                rest = &rest[2..];
            } else {
                let command = first >> 5;
                let (Some(&high), Some(&low)) = (rest.get(1), rest.get(2)) else {
                    break;
                };
                let code = (u16::from(high) << 4) | u16::from(low >> 4);
                let pd = (first >> 1) & 0x3;
                match command {
                    0b010 => {
                        self.code = code;
                        self.power_down = pd;
                    }
                    0b011 => {
                        self.code = code;
                        self.power_down = pd;
                        self.eeprom_pending = Some((code, pd));
                        self.eeprom_busy_until_ns = Some(now_ns + self.eeprom_write_ns);
                        rest = &[];
                        continue;
                    }
                    _ => {} // reserved commands are ignored
                }
                rest = &rest[3..];
            }
        }
        Ok((self.code, self.power_down) != before)
    }

    /// The read: status and DAC register, then the EEPROM, repeating.
    pub fn read(&mut self, now_ns: u64, buf: &mut [u8]) -> Result<(), Nack> {
        self.update(now_ns);
        let ready = if self.eeprom_busy_until_ns.is_some() {
            0
        } else {
            0x80
        };
        let bytes = [
            ready | 0x40 | (self.power_down << 1),
            (self.code >> 4) as u8,
            ((self.code & 0xF) << 4) as u8,
            (self.eeprom_power_down << 5) | ((self.eeprom_code >> 8) as u8 & 0x0F),
            (self.eeprom_code & 0xFF) as u8,
        ];
        for (k, b) in buf.iter_mut().enumerate() {
            *b = bytes[k % 5];
        }
        Ok(())
    }
}

/// Simulated TI ADS1115.
#[derive(Debug, Clone)]
pub struct SimAds1115 {
    /// What AIN0 … AIN3 are wired to.
    pub inputs: [Wire; 4],
    /// The supply (V): inputs are clamped to −0.3 … VDD + 0.3 V.
    pub supply_v: f64,
    conversion: i16,
    config: u16,
    lo_thresh: u16,
    hi_thresh: u16,
    pointer: u8,
    /// (end time, MUX field, PGA field) of the running conversion.
    converting: Option<(u64, u16, u16)>,
    /// The oscillator's error: +0.05 makes every conversion 5 % slower.
    pub oscillator_error: f64,
    /// Fault: another chip at the address (a TMP102-like sensor, pointer
    /// register alike): its config register reads 0x60A0 and keeps nothing.
    pub impostor: bool,
}

impl SimAds1115 {
    /// Switched to continuous mode (MODE = 0) at `now_ns`, as another
    /// program would: it starts converting and goes on.
    pub fn set_continuous(&mut self, now_ns: u64) {
        self.config &= !0x0100;
        if self.converting.is_none() {
            let mux = (self.config >> 12) & 0x7;
            let pga = (self.config >> 9) & 0x7;
            self.converting = Some((now_ns + self.conversion_ns(), mux, pga));
        }
    }

    /// Whether it is in continuous mode.
    pub fn continuous(&self) -> bool {
        self.config & 0x0100 == 0
    }

    /// At power-up: config 0x8583 (single-shot, powered down, AIN0/AIN1, ±2.048 V, 128 SPS).
    pub fn new(supply_v: f64) -> Self {
        Self {
            inputs: [Wire::None; 4],
            supply_v,
            conversion: 0,
            config: 0x8583,
            lo_thresh: 0x8000,
            hi_thresh: 0x7FFF,
            pointer: 0,
            converting: None,
            oscillator_error: 0.0,
            impostor: false,
        }
    }

    fn conversion_ns(&self) -> u64 {
        let rate = [8.0, 16.0, 32.0, 64.0, 128.0, 250.0, 475.0, 860.0]
            [usize::from((self.config >> 5) & 0x7)];
        (1e9 / rate * (1.0 + self.oscillator_error)).round() as u64 + 25_000
    }

    fn sample(&self, mux: u16, pga: u16, now_ns: u64, analog: &mut Analog) -> i16 {
        let fsr = [6.144, 4.096, 2.048, 1.024, 0.512, 0.256, 0.256, 0.256][usize::from(pga & 0x7)];
        // Single-ended inputs only (MUX 100 … 111); differential pairs read 0 here.
        let volts = if mux >= 4 {
            let wire = self.inputs[usize::from(mux - 4)];
            analog.volts(wire, now_ns).clamp(-0.3, self.supply_v + 0.3)
        } else {
            0.0
        };
        (volts / fsr * 32768.0).round().clamp(-32768.0, 32767.0) as i16
    }

    fn update(&mut self, now_ns: u64, analog: &mut Analog) {
        if let Some((until, mux, pga)) = self.converting {
            if now_ns >= until {
                self.conversion = self.sample(mux, pga, now_ns, analog);
                let continuous = self.config & 0x0100 == 0;
                self.converting = if continuous {
                    let current_mux = (self.config >> 12) & 0x7;
                    let current_pga = (self.config >> 9) & 0x7;
                    Some((now_ns + self.conversion_ns(), current_mux, current_pga))
                } else {
                    None
                };
            }
        }
    }

    /// A write: the pointer, then (for a 16-bit register) its two bytes, MSB first.
    pub fn write(&mut self, now_ns: u64, bytes: &[u8], analog: &mut Analog) -> Result<(), Nack> {
        self.update(now_ns, analog);
        let Some((&pointer, value)) = bytes.split_first() else {
            return Ok(());
        };
        self.pointer = pointer & 0x3;
        if self.impostor {
            return Ok(());
        }
        if let [high, low, ..] = value {
            let word = u16::from_be_bytes([*high, *low]);
            match self.pointer {
                0 => {} // the conversion register is read only
                1 => {
                    // OS is not stored: it reads the converter's state.
                    self.config = (word & 0x7FFF) | (self.config & 0x8000);
                    let single_shot = word & 0x0100 != 0;
                    let start = word & 0x8000 != 0 || !single_shot;
                    // "Writing a 1 to the OS bit while a conversion is ongoing has no effect."
                    if start && self.converting.is_none() {
                        let mux = (word >> 12) & 0x7;
                        let pga = (word >> 9) & 0x7;
                        self.converting = Some((now_ns + self.conversion_ns(), mux, pga));
                    }
                }
                2 => self.lo_thresh = word,
                _ => self.hi_thresh = word,
            }
        }
        Ok(())
    }

    /// A read of the pointed register; the config's OS bit reads 1 when idle.
    pub fn read(&mut self, now_ns: u64, buf: &mut [u8], analog: &mut Analog) -> Result<(), Nack> {
        self.update(now_ns, analog);
        let word = match self.pointer {
            1 if self.impostor => 0x60A0,
            0 => self.conversion as u16,
            1 => {
                let os = if self.converting.is_some() { 0 } else { 0x8000 };
                (self.config & 0x7FFF) | os
            }
            2 => self.lo_thresh,
            _ => self.hi_thresh,
        };
        let bytes = word.to_be_bytes();
        for (k, b) in buf.iter_mut().enumerate() {
            *b = bytes[k % 2];
        }
        Ok(())
    }
}

/// Simulated TI TCA9548A.
#[derive(Debug, Clone, Default)]
pub struct SimTca9548a {
    /// The control byte (bit n connects port n).
    pub control: u8,
    /// Fault: the control byte is stuck at this mask until a reset.
    pub stuck: Option<u8>,
    /// The RESET line is held low.
    pub in_reset: bool,
    /// Fault: a 4-port mux (a PCA9546A-like part): control bits 7:4 read 0.
    pub four_ports: bool,
}

impl SimTca9548a {
    /// One-byte write (the last byte of a longer write wins).
    pub fn write(&mut self, bytes: &[u8]) -> Result<(), Nack> {
        if self.in_reset {
            return Err(Nack);
        }
        if let Some(&last) = bytes.last() {
            let ports = if self.four_ports { 0x0F } else { 0xFF };
            self.control = self.stuck.unwrap_or(last) & ports;
        }
        Ok(())
    }

    /// One-byte read of the control register.
    pub fn read(&mut self, buf: &mut [u8]) -> Result<(), Nack> {
        if self.in_reset {
            return Err(Nack);
        }
        buf.iter_mut().for_each(|b| *b = self.control);
        Ok(())
    }

    /// The RESET line: low clears the control byte (and a stuck fault).
    pub fn set_reset(&mut self, asserted: bool) {
        if asserted {
            self.control = 0;
            self.stuck = None;
        }
        self.in_reset = asserted;
    }
}

/// Simulated GPIO expander: MCP23017 (registers, BANK = 0) or PCF8574 (one port).
#[derive(Debug, Clone)]
pub struct SimExpander {
    /// MCP23017 (true) or PCF8574 (false).
    pub mcp23017: bool,
    registers: [u8; 0x16],
    pointer: u8,
    /// PCF8574: the port latch (1 = weak high).
    port: u8,
}

impl SimExpander {
    /// At power-up: MCP23017 IODIR = 0xFF (inputs), latches 0; PCF8574 all high.
    pub fn new(mcp23017: bool) -> Self {
        let mut registers = [0u8; 0x16];
        registers[0x00] = 0xFF;
        registers[0x01] = 0xFF;
        Self {
            mcp23017,
            registers,
            pointer: 0,
            port: 0xFF,
        }
    }

    /// Each pin: `Some(level)` when driven, `None` when an input (released by its pull resistor).
    pub fn pin(&self, pin: u8) -> Option<bool> {
        if self.mcp23017 {
            let (dir, lat) = if pin < 8 {
                (self.registers[0x00], self.registers[0x14])
            } else {
                (self.registers[0x01], self.registers[0x15])
            };
            let bit = 1 << (pin % 8);
            (dir & bit == 0).then_some(lat & bit != 0)
        } else {
            // A PCF8574 pin is driven low, or weakly high (which an input also reads).
            Some(self.port & (1 << pin) != 0)
        }
    }

    /// A write; returns whether a pin may have changed.
    pub fn write(&mut self, bytes: &[u8]) -> Result<bool, Nack> {
        if !self.mcp23017 {
            if let Some(&last) = bytes.last() {
                self.port = last;
                return Ok(true);
            }
            return Ok(false);
        }
        let Some((&reg, values)) = bytes.split_first() else {
            return Ok(false);
        };
        if usize::from(reg) >= self.registers.len() {
            return Err(Nack);
        }
        self.pointer = reg;
        for &v in values {
            let r = usize::from(self.pointer);
            match r {
                // A write to GPIO writes the latch.
                0x12 | 0x13 => self.registers[r + 2] = v,
                // IOCON has two addresses (BANK = 0).
                0x0A | 0x0B => {
                    self.registers[0x0A] = v;
                    self.registers[0x0B] = v;
                }
                0x0E..=0x11 => {} // INTF, INTCAP are read only
                _ => self.registers[r] = v,
            }
            self.pointer = ((self.pointer as usize + 1) % self.registers.len()) as u8;
        }
        Ok(!values.is_empty())
    }

    /// A read from the pointer on (MCP23017), or the port's levels (PCF8574).
    pub fn read(&mut self, buf: &mut [u8]) -> Result<(), Nack> {
        if !self.mcp23017 {
            buf.iter_mut().for_each(|b| *b = self.port);
            return Ok(());
        }
        for b in buf.iter_mut() {
            let r = usize::from(self.pointer);
            *b = match r {
                // GPIO reads the pins: driven outputs their latch, inputs 0 (pulled down).
                0x12 | 0x13 => {
                    let (dir, lat) = (self.registers[r - 0x12], self.registers[r + 2]);
                    lat & !dir
                }
                _ => self.registers[r],
            };
            self.pointer = ((self.pointer as usize + 1) % self.registers.len()) as u8;
        }
        Ok(())
    }
}
