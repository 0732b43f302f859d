//! Byte-level decoding and encoding of C3D numbers for the three processor types.
//!
//! C3D stores 16-bit integers and 32-bit floats in the byte order and float format of the
//! machine that wrote the file, recorded in the parameter section's fourth byte (83 + n):
//! Intel (little-endian IEEE 754), DEC (little-endian integers, VAX F-floating reals) and
//! MIPS/SGI (big-endian IEEE 754). Everything here is bounds-checked: a read past the end of
//! the buffer is a [`C3dError`] naming the byte offset, never a panic.

use super::C3dError;

/// The processor that wrote a C3D file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Processor {
    Intel,
    Dec,
    Mips,
}

impl Processor {
    /// The processor for the parameter section's type byte (84, 85, 86).
    pub fn from_byte(b: u8) -> Option<Processor> {
        match b {
            84 => Some(Processor::Intel),
            85 => Some(Processor::Dec),
            86 => Some(Processor::Mips),
            _ => None,
        }
    }

    pub fn to_byte(self) -> u8 {
        match self {
            Processor::Intel => 84,
            Processor::Dec => 85,
            Processor::Mips => 86,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Processor::Intel => "Intel",
            Processor::Dec => "DEC",
            Processor::Mips => "MIPS",
        }
    }

    pub fn u16_from(self, b: [u8; 2]) -> u16 {
        match self {
            Processor::Mips => u16::from_be_bytes(b),
            _ => u16::from_le_bytes(b),
        }
    }

    pub fn i16_from(self, b: [u8; 2]) -> i16 {
        self.u16_from(b) as i16
    }

    pub fn f32_from(self, b: [u8; 4]) -> f32 {
        match self {
            Processor::Intel => f32::from_le_bytes(b),
            Processor::Mips => f32::from_be_bytes(b),
            Processor::Dec => vax_to_f32(b),
        }
    }

    pub fn u16_to(self, v: u16) -> [u8; 2] {
        match self {
            Processor::Mips => v.to_be_bytes(),
            _ => v.to_le_bytes(),
        }
    }

    pub fn f32_to(self, v: f32) -> [u8; 4] {
        match self {
            Processor::Intel => v.to_le_bytes(),
            Processor::Mips => v.to_be_bytes(),
            Processor::Dec => f32_to_vax(v),
        }
    }
}

/// VAX F-floating as stored by DEC machines: two little-endian 16-bit words, the first holding
/// sign, 8-bit exponent (bias 128) and the high 7 fraction bits, the second the low 16. With the
/// words swapped the bit layout is IEEE's, but the VAX value is 0.1f × 2^(e−128) against IEEE's
/// 1.f × 2^(e−127), i.e. four times the IEEE reading. Exponent 0 is zero (VAX has no
/// denormals).
fn vax_to_f32(b: [u8; 4]) -> f32 {
    let ieee = u32::from_le_bytes([b[2], b[3], b[0], b[1]]);
    if (ieee >> 23) & 0xff == 0 {
        return 0.0;
    }
    let exp = (ieee >> 23) & 0xff;
    if exp > 2 {
        // Subtracting 2 from the exponent divides by four exactly.
        f32::from_bits(ieee - (2 << 23))
    } else {
        // Tiny values become IEEE subnormals; the division rounds, as it must.
        f32::from_bits(ieee) / 4.0
    }
}

/// The inverse of [`vax_to_f32`]. Values beyond VAX's range (|v| ≥ 2^127, NaN) cannot be
/// represented; they are written as the largest VAX magnitude, and NaN as zero, because VAX has
/// no NaN (the writer never writes DEC files; this exists for tests of the DEC reader).
fn f32_to_vax(v: f32) -> [u8; 4] {
    if v == 0.0 || v.is_nan() || v.is_subnormal() {
        return [0; 4];
    }
    let bits = v.to_bits();
    let exp = (bits >> 23) & 0xff;
    let vax_bits = if exp >= 254 {
        (bits & 0x8000_0000) | 0x7fff_ffff
    } else {
        bits + (2 << 23)
    };
    let le = vax_bits.to_le_bytes();
    [le[2], le[3], le[0], le[1]]
}

/// A bounds-checked view of the file's bytes that reports errors with the file name and offset.
pub struct Bytes<'a> {
    pub data: &'a [u8],
    pub file: &'a str,
}

impl<'a> Bytes<'a> {
    pub fn err(
        &self,
        offset: usize,
        expected: impl Into<String>,
        found: impl Into<String>,
    ) -> C3dError {
        C3dError::Format {
            file: self.file.to_string(),
            offset: offset as u64,
            expected: expected.into(),
            found: found.into(),
        }
    }

    pub fn slice(&self, offset: usize, len: usize, what: &str) -> Result<&'a [u8], C3dError> {
        match offset.checked_add(len) {
            Some(end) if end <= self.data.len() => Ok(&self.data[offset..end]),
            _ => Err(self.err(
                offset,
                format!("{len} bytes of {what}"),
                format!("end of file ({} bytes in all)", self.data.len()),
            )),
        }
    }

    pub fn u8(&self, offset: usize, what: &str) -> Result<u8, C3dError> {
        Ok(self.slice(offset, 1, what)?[0])
    }

    pub fn u16(&self, p: Processor, offset: usize, what: &str) -> Result<u16, C3dError> {
        let s = self.slice(offset, 2, what)?;
        Ok(p.u16_from([s[0], s[1]]))
    }

    pub fn i16(&self, p: Processor, offset: usize, what: &str) -> Result<i16, C3dError> {
        Ok(self.u16(p, offset, what)? as i16)
    }

    pub fn f32(&self, p: Processor, offset: usize, what: &str) -> Result<f32, C3dError> {
        let s = self.slice(offset, 4, what)?;
        Ok(p.f32_from([s[0], s[1], s[2], s[3]]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vax_f_floating_known_encodings() {
        // VAX F 1.0 is the 16-bit words 0x4080, 0x0000 (sign 0, exponent 129, fraction 0:
        // 0.5 × 2^(129−128)); stored little-endian that is 80 40 00 00.
        assert_eq!(Processor::Dec.f32_from([0x80, 0x40, 0x00, 0x00]), 1.0);
        // −2.5 = −0.625 × 2^2: exponent 130, fraction .01 after the hidden 0.1,
        // so the words are 0xC120 0x0000.
        assert_eq!(Processor::Dec.f32_from([0x20, 0xC1, 0x00, 0x00]), -2.5);
        assert_eq!(Processor::Dec.f32_to(1.0), [0x80, 0x40, 0x00, 0x00]);
        assert_eq!(Processor::Dec.f32_to(-2.5), [0x20, 0xC1, 0x00, 0x00]);
        for v in [0.0f32, 123.456, -0.001, 1e-30, 3.0e30] {
            assert_eq!(Processor::Dec.f32_from(Processor::Dec.f32_to(v)), v);
        }
    }

    #[test]
    fn byte_orders() {
        assert_eq!(Processor::Mips.u16_from([0x01, 0x02]), 0x0102);
        assert_eq!(Processor::Intel.u16_from([0x01, 0x02]), 0x0201);
        assert_eq!(Processor::Mips.f32_from([0x3f, 0x80, 0, 0]), 1.0);
        assert_eq!(Processor::from_byte(85), Some(Processor::Dec));
        assert_eq!(Processor::from_byte(83), None);
    }
}
