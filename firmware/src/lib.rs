//! What the firmware's two boards share: semihosting output as a `core::fmt::Write`.
#![no_std]

use cortex_m_semihosting::hio;

/// Semihosting stdout as a `core::fmt::Write`.
pub struct Out(pub hio::HostStream);

impl core::fmt::Write for Out {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        self.0.write_all(s.as_bytes()).map_err(|_| core::fmt::Error)
    }
}
