//! Little-endian byte writer and reader over caller-provided buffers, and CRC-32: the bytes
//! under [`crate::snapshot`]'s format.
//!
//! This module is a leaf: it knows nothing of the learner. The format (which value goes
//! where) is [`crate::snapshot`]'s; each part of the learner writes and reads its own values
//! through [`Writer`] and [`Reader`].
//!
//! # Guarantees
//! Nothing here allocates or panics. A [`Writer`] drops what does not fit and a [`Reader`]
//! yields zeros past the end of its buffer; callers check the buffer's length before they
//! write or read, so neither happens on a buffer of the right size.

/// CRC-32 lookup table of the reflected IEEE 802.3 polynomial `0xEDB88320`.
const CRC_TABLE: [u32; 256] = {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// CRC-32 (IEEE 802.3, CRC-32/ISO-HDLC: reflected, initial value and final XOR `0xFFFFFFFF`)
/// of `data`.
pub fn crc32(data: &[u8]) -> u32 {
    crc32_update(0, data)
}

/// Continues a CRC-32 computation: `crc32_update(crc32(a), b) == crc32(a ++ b)`.
pub(crate) fn crc32_update(crc: u32, data: &[u8]) -> u32 {
    let mut c = !crc;
    for &b in data {
        c = CRC_TABLE[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

/// Sequential little-endian writer over a buffer whose length was checked beforehand.
pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    pub(crate) fn bytes(&mut self, b: &[u8]) {
        if let Some(dst) = self.buf.get_mut(self.pos..self.pos + b.len()) {
            dst.copy_from_slice(b);
        }
        self.pos += b.len();
    }
    pub(crate) fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn f32s(&mut self, v: &[f32]) {
        for &x in v {
            self.f32(x);
        }
    }
    /// A flag among `f32`s: 1.0 or 0.0.
    pub(crate) fn flag(&mut self, v: bool) {
        self.f32(if v { 1.0 } else { 0.0 });
    }
}

/// Sequential little-endian reader; reads past the end yield zeros (callers check the length
/// first, so that never happens on a validated buffer).
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    pub(crate) fn seek(&mut self, pos: usize) {
        self.pos = pos;
    }
    pub(crate) fn pos(&self) -> usize {
        self.pos
    }
    pub(crate) fn array<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        if let Some(src) = self.buf.get(self.pos..self.pos + N) {
            out.copy_from_slice(src);
        }
        self.pos += N;
        out
    }
    pub(crate) fn u8(&mut self) -> u8 {
        self.array::<1>()[0]
    }
    pub(crate) fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.array())
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.array())
    }
    pub(crate) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.array())
    }
    pub(crate) fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.array())
    }
    pub(crate) fn f32s(&mut self, out: &mut [f32]) {
        for x in out {
            *x = self.f32();
        }
    }
    /// A flag written by [`Writer::flag`]: any nonzero value is set.
    pub(crate) fn flag(&mut self) -> bool {
        self.f32() != 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Standard check value of CRC-32/ISO-HDLC.
    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32_update(crc32(b"12345"), b"6789"), 0xCBF4_3926);
    }

    /// What a writer writes, a reader reads back; past the end, the writer drops and the
    /// reader yields zeros.
    #[test]
    fn writer_and_reader_agree_and_stop_at_the_end() {
        let mut buf = [0u8; 24];
        let mut w = Writer::new(&mut buf);
        w.u16(0xBEEF);
        w.u32(7);
        w.u64(u64::MAX - 1);
        w.f32(-1.5);
        w.flag(true);
        w.f32s(&[2.0, 3.0]); // 8 bytes past the end: dropped
        let mut r = Reader::new(&buf);
        assert_eq!(r.u16(), 0xBEEF);
        assert_eq!(r.u32(), 7);
        assert_eq!(r.u64(), u64::MAX - 1);
        assert_eq!(r.f32(), -1.5);
        assert!(r.flag());
        assert_eq!(r.pos(), 22);
        let mut rest = [9.0f32; 2];
        r.f32s(&mut rest);
        assert_eq!(rest, [0.0, 0.0]);
        r.seek(0);
        assert_eq!(r.u8(), 0xEF);
    }
}
