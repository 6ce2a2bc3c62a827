//! Fast text output: a chunked byte buffer with integer (decimal, hex) and
//! shortest-round-trip float formatting (zmij). `write!`/`format_args!` go
//! through the `fmt` machinery per number, which is several times slower
//! than this.

use std::io::{self, Write};

/// Flush to the sink once this many bytes are pending.
const CHUNK: usize = 1 << 16;

/// Accumulates output and forwards it to `sink` in [`CHUNK`]-sized writes.
pub(crate) struct Out<'w, W: Write + ?Sized> {
    sink: &'w mut W,
    buf: Vec<u8>,
    zmij: zmij::Buffer,
    itoa: itoa::Buffer,
}

impl<'w, W: Write + ?Sized> Out<'w, W> {
    pub fn new(sink: &'w mut W) -> Self {
        Out {
            sink,
            buf: Vec::with_capacity(CHUNK + 256),
            zmij: zmij::Buffer::new(),
            itoa: itoa::Buffer::new(),
        }
    }

    /// Call after every small item; flushes when the chunk is full.
    #[inline]
    pub fn maybe_flush(&mut self) -> io::Result<()> {
        if self.buf.len() >= CHUNK {
            self.sink.write_all(&self.buf)?;
            self.buf.clear();
        }
        Ok(())
    }

    /// Flushes everything, including the sink.
    pub fn finish(mut self) -> io::Result<()> {
        self.sink.write_all(&self.buf)?;
        self.buf.clear();
        self.sink.flush()
    }

    #[inline]
    pub fn bytes(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
    }

    #[inline]
    pub fn str(&mut self, s: &str) {
        self.buf.extend_from_slice(s.as_bytes());
    }

    #[inline]
    pub fn byte(&mut self, b: u8) {
        self.buf.push(b);
    }

    /// Decimal integer.
    #[inline]
    pub fn dec(&mut self, v: u64) {
        self.buf.extend_from_slice(self.itoa.format(v).as_bytes());
    }

    /// Lower-case hexadecimal integer, no prefix.
    #[inline]
    pub fn hex(&mut self, v: u64) {
        let mut tmp = [0u8; 16];
        let mut i = tmp.len();
        let mut v = v;
        loop {
            i -= 1;
            tmp[i] = b"0123456789abcdef"[(v & 0xf) as usize];
            v >>= 4;
            if v == 0 {
                break;
            }
        }
        self.buf.extend_from_slice(&tmp[i..]);
    }

    /// Shortest decimal that round-trips (e.g. `1.0`, `0.25`, `1e-7`,
    /// `3e+20`), by zmij: the same digits as ryu, in about a third of its
    /// time (2M coordinates: 97 against 256-340 ms). Callers guarantee
    /// finiteness (validate rejects non-finite points).
    #[inline]
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(self.zmij.format(v).as_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::Out;

    #[test]
    fn formats() {
        let mut v = Vec::new();
        let mut o = Out::new(&mut v);
        for x in [0u64, 9, 10, 255, 0x1234_abcd] {
            o.hex(x);
            o.byte(b' ');
        }
        o.dec(1234567);
        o.byte(b' ');
        for x in [0.0, 1.0, -2.5, 1e-7, 3.0e20] {
            o.f64(x);
            o.byte(b' ');
        }
        o.finish().unwrap();
        assert_eq!(
            String::from_utf8(v).unwrap(),
            "0 9 a ff 1234abcd 1234567 0.0 1.0 -2.5 1e-7 3e+20 "
        );
    }

    #[test]
    fn an_item_longer_than_a_chunk_grows_the_buffer() {
        let long = "x".repeat(3 * super::CHUNK + 7);
        let mut v = Vec::new();
        let mut o = Out::new(&mut v);
        o.dec(42);
        o.str(&long);
        o.maybe_flush().unwrap();
        o.dec(7);
        o.finish().unwrap();
        assert_eq!(v, format!("42{long}7").into_bytes());
    }

    proptest::proptest! {
        /// Integers read as the standard library's formatting writes them,
        /// at every width (an independent reference for both formatters).
        #[test]
        fn integers_match_std_formatting(v in proptest::num::u64::ANY, shift in 0u32..64) {
            let v = v >> shift;
            let mut out = Vec::new();
            let mut o = Out::new(&mut out);
            o.dec(v);
            o.byte(b' ');
            o.hex(v);
            o.finish().unwrap();
            proptest::prop_assert_eq!(String::from_utf8(out).unwrap(), format!("{v} {v:x}"));
        }
    }
}
