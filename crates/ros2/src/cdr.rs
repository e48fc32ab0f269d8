//! CDR (OMG XCDR1, little-endian) as ROS 2 puts it on the wire: a 4-byte encapsulation header
//! `00 01 00 00`, then each primitive aligned to its own size (at most 8) counted from the end
//! of the header; strings as a `u32` length that counts a trailing NUL; sequences as a `u32`
//! count then their elements.

/// The encapsulation header of little-endian plain CDR.
pub const HEADER_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    #[error("{0} bytes are too short for a CDR encapsulation header")]
    NoHeader(usize),
    #[error("encapsulation {0:02x?} is not little-endian plain CDR (00 01 00 00)")]
    Encapsulation([u8; 2]),
    #[error("message ends early: {needed} more bytes needed at offset {at}")]
    Truncated { at: usize, needed: usize },
    #[error("a string at offset {0} is not NUL-terminated UTF-8")]
    BadString(usize),
    #[error("a sequence of {count} elements at offset {at} cannot fit in the {left} bytes left")]
    Oversized { at: usize, count: usize, left: usize },
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
}

/// Writes one message body after the header.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    pub fn new() -> Self {
        Self::with_capacity(64)
    }

    pub fn with_capacity(bytes: usize) -> Self {
        let mut buf = Vec::with_capacity(bytes + HEADER_LE.len());
        buf.extend_from_slice(&HEADER_LE);
        Self { buf }
    }

    /// The header and the body.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }

    fn align(&mut self, n: usize) {
        let body = self.buf.len() - HEADER_LE.len();
        let pad = (n - body % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn i8(&mut self, v: i8) {
        self.buf.push(v as u8);
    }
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn string(&mut self, s: &str) {
        self.count(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// A sequence's element count.
    pub fn count(&mut self, n: usize) {
        // ROS sequences are bounded by u32; a message never gets near it (Message::MAX_BYTES).
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
}

/// Reads one message.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    at: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header.
    pub fn new(bytes: &'a [u8]) -> Result<Self, CdrError> {
        if bytes.len() < HEADER_LE.len() {
            return Err(CdrError::NoHeader(bytes.len()));
        }
        if bytes[..2] != HEADER_LE[..2] {
            return Err(CdrError::Encapsulation([bytes[0], bytes[1]]));
        }
        Ok(Self { body: &bytes[HEADER_LE.len()..], at: 0 })
    }

    /// Fails unless every byte was read (padding a writer may add at the end aside).
    pub fn finish(self) -> Result<(), CdrError> {
        let left = self.body.len() - self.at;
        // Some writers pad the body to a multiple of 4.
        if left < 4 && self.body[self.at..].iter().all(|&b| b == 0) {
            Ok(())
        } else {
            Err(CdrError::Trailing(left))
        }
    }

    fn align(&mut self, n: usize) -> Result<(), CdrError> {
        let pad = (n - self.at % n) % n;
        self.take(pad).map(|_| ())
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], CdrError> {
        let left = self.body.len() - self.at;
        if n > left {
            return Err(CdrError::Truncated { at: self.at + HEADER_LE.len(), needed: n - left });
        }
        let s = &self.body[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], CdrError> {
        self.align(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    pub fn u8(&mut self) -> Result<u8, CdrError> {
        Ok(self.take(1)?[0])
    }
    pub fn i8(&mut self) -> Result<i8, CdrError> {
        Ok(self.take(1)?[0] as i8)
    }
    pub fn bool(&mut self) -> Result<bool, CdrError> {
        Ok(self.take(1)?[0] != 0)
    }
    pub fn i32(&mut self) -> Result<i32, CdrError> {
        self.array().map(i32::from_le_bytes)
    }
    pub fn u32(&mut self) -> Result<u32, CdrError> {
        self.array().map(u32::from_le_bytes)
    }
    pub fn f32(&mut self) -> Result<f32, CdrError> {
        self.array().map(f32::from_le_bytes)
    }
    pub fn f64(&mut self) -> Result<f64, CdrError> {
        self.array().map(f64::from_le_bytes)
    }

    /// A sequence's element count, refused when `elem_bytes`-sized elements cannot fit in what is
    /// left (a corrupt count never allocates).
    pub fn count(&mut self, elem_bytes: usize) -> Result<usize, CdrError> {
        let at = self.at + HEADER_LE.len();
        let count = self.u32()? as usize;
        let left = self.body.len() - self.at;
        if count.saturating_mul(elem_bytes.max(1)) > left {
            return Err(CdrError::Oversized { at, count, left });
        }
        Ok(count)
    }

    pub fn string(&mut self) -> Result<String, CdrError> {
        let at = self.at + HEADER_LE.len();
        let n = self.count(1)?;
        let raw = self.take(n)?;
        match raw.split_last() {
            Some((0, text)) => std::str::from_utf8(text).map(str::to_owned).map_err(|_| CdrError::BadString(at)),
            _ => Err(CdrError::BadString(at)),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn primitives_are_aligned_from_the_end_of_the_header() {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.5);
        w.string("ab");
        w.i32(-2);
        let b = w.finish();
        // header, u8, 7 bytes of padding, f64, u32 length 3, "ab\0", 1 byte of padding, i32
        assert_eq!(&b[..4], &HEADER_LE);
        assert_eq!(b[4], 7);
        assert_eq!(&b[5..12], &[0; 7]);
        assert_eq!(&b[12..20], &1.5f64.to_le_bytes());
        assert_eq!(&b[20..24], &3u32.to_le_bytes());
        assert_eq!(&b[24..27], b"ab\0");
        assert_eq!(b[27], 0);
        assert_eq!(&b[28..32], &(-2i32).to_le_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u8().unwrap(), 7);
        assert_eq!(r.f64().unwrap(), 1.5);
        assert_eq!(r.string().unwrap(), "ab");
        assert_eq!(r.i32().unwrap(), -2);
        r.finish().unwrap();
    }

    #[test]
    fn bad_bytes_are_typed_errors() {
        assert_eq!(CdrReader::new(&[0, 1]).unwrap_err(), CdrError::NoHeader(2));
        assert_eq!(CdrReader::new(&[0, 0, 0, 0]).unwrap_err(), CdrError::Encapsulation([0, 0]));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 2]).unwrap();
        assert!(matches!(r.u32(), Err(CdrError::Truncated { .. })));
        // A count of 2^32-1 floats in 4 bytes is refused before anything is allocated.
        let mut r = CdrReader::new(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, 0, 0, 0, 0]).unwrap();
        assert!(matches!(r.count(4), Err(CdrError::Oversized { .. })));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b']).unwrap();
        assert_eq!(r.string().unwrap_err(), CdrError::BadString(4));
        let r = CdrReader::new(&[0, 1, 0, 0, 1, 2, 3, 4, 5]).unwrap();
        assert_eq!(r.finish().unwrap_err(), CdrError::Trailing(5));
    }
}
