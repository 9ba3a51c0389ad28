//! A lossless JPEG encoder (ITU-T T.81 process 14, first-order prediction: DICOM's transfer
//! syntax 1.2.840.10008.1.2.4.70) for grey 16-bit images, so that [`super::dicom_export`] can
//! write a series the way many PACS archive it and the reader's JPEG-lossless path is tested on
//! grey images. One scan, predictor 1 (the left neighbour; the row above in the first column),
//! no point transform, a Huffman table fitted to the image's differences (T.81 Annex K.2).

/// Encode `samples` (`width` × `height`, row by row) as one lossless JPEG stream.
///
/// # Panics
/// When `samples` does not hold `width × height` values or a side is 0 or over 65535.
#[must_use]
pub fn encode(samples: &[u16], width: usize, height: usize) -> Vec<u8> {
    assert!(width > 0 && height > 0 && width <= 65535 && height <= 65535);
    assert_eq!(samples.len(), width * height);
    // Differences from the prediction, modulo 2¹⁶, and their categories (bits needed).
    let diffs: Vec<i32> = (0..samples.len())
        .map(|i| {
            let (x, y) = (i % width, i / width);
            let predicted = match (x, y) {
                (0, 0) => 1 << 15,
                (0, _) => i32::from(samples[i - width]),
                _ => i32::from(samples[i - 1]),
            };
            // −32768 stands for +32768: category 16, no extra bits.
            i32::from((i32::from(samples[i]) - predicted) as i16)
        })
        .collect();
    let category = |d: i32| {
        if d == -32768 {
            16
        } else {
            32 - d.unsigned_abs().leading_zeros()
        }
    };
    let mut counts = [0u64; 17];
    for &d in &diffs {
        counts[category(d) as usize] += 1;
    }
    let (bits, values) = huffman_table(&counts);
    let codes = canonical_codes(&bits, &values);

    let mut out = vec![0xFF, 0xD8]; // SOI
    // SOF3: lossless, Huffman; 16-bit precision, one component.
    out.extend([0xFF, 0xC3, 0, 11, 16]);
    out.extend((height as u16).to_be_bytes());
    out.extend((width as u16).to_be_bytes());
    out.extend([1, 1, 0x11, 0]);
    // DHT: DC table 0.
    out.extend([0xFF, 0xC4]);
    out.extend(((2 + 1 + 16 + values.len()) as u16).to_be_bytes());
    out.push(0x00);
    out.extend(&bits[1..]);
    out.extend(&values);
    // SOS: one component, table 0, predictor 1, point transform 0.
    out.extend([0xFF, 0xDA, 0, 8, 1, 1, 0x00, 1, 0, 0]);
    let mut w = BitWriter { out, acc: 0, n: 0 };
    for &d in &diffs {
        let c = category(d);
        let (code, len) = codes[c as usize];
        w.put(u32::from(code), u32::from(len));
        if c > 0 && c < 16 {
            let extra = if d < 0 { d + (1 << c) - 1 } else { d };
            w.put(extra as u32, c);
        }
    }
    let mut out = w.finish();
    out.extend([0xFF, 0xD9]); // EOI
    out
}

/// Bits, most significant first, with a 0x00 stuffed after every 0xFF byte.
struct BitWriter {
    out: Vec<u8>,
    acc: u64,
    n: u32,
}

impl BitWriter {
    fn put(&mut self, value: u32, len: u32) {
        self.acc = (self.acc << len) | u64::from(value & ((1u32 << len) - 1));
        self.n += len;
        while self.n >= 8 {
            self.n -= 8;
            let byte = (self.acc >> self.n) as u8;
            self.out.push(byte);
            if byte == 0xFF {
                self.out.push(0x00);
            }
        }
    }

    /// The last byte padded with 1 bits.
    fn finish(mut self) -> Vec<u8> {
        if self.n > 0 {
            let pad = 8 - self.n;
            self.put((1 << pad) - 1, pad);
        }
        self.out
    }
}

/// T.81 Annex K.2: code lengths from the frequencies (a reserved symbol keeps the all-ones code
/// free), limited to 16 bits; returns BITS (`bits[l]` codes of length `l`) and HUFFVAL.
fn huffman_table(counts: &[u64; 17]) -> ([u8; 17], Vec<u8>) {
    // Symbols 0–16 and the reserved 17, with their frequencies; unused symbols take no code.
    let mut freq: Vec<u64> = counts.to_vec();
    freq.push(1);
    let n = freq.len();
    let mut size = vec![0usize; n];
    let mut others: Vec<Option<usize>> = vec![None; n];
    loop {
        // The two least frequent live symbols (the larger index first among equals, as K.2).
        let mut v1: Option<usize> = None;
        for i in 0..n {
            if freq[i] > 0 && v1.is_none_or(|v| freq[i] <= freq[v]) {
                v1 = Some(i);
            }
        }
        let v1 = v1.expect("the reserved symbol is always live");
        let mut v2: Option<usize> = None;
        for i in 0..n {
            if i != v1 && freq[i] > 0 && v2.is_none_or(|v| freq[i] <= freq[v]) {
                v2 = Some(i);
            }
        }
        let Some(v2) = v2 else { break };
        freq[v1] += freq[v2];
        freq[v2] = 0;
        let mut a = v1;
        size[a] += 1;
        while let Some(next) = others[a] {
            a = next;
            size[a] += 1;
        }
        others[a] = Some(v2);
        let mut b = v2;
        size[b] += 1;
        while let Some(next) = others[b] {
            b = next;
            size[b] += 1;
        }
    }
    let mut bits = [0usize; 33];
    for &s in &size {
        if s > 0 {
            bits[s.min(32)] += 1;
        }
    }
    // K.3's adjustment: no code longer than 16 bits.
    let mut i = 32;
    while i > 16 {
        while bits[i] > 0 {
            let mut j = i - 2;
            while bits[j] == 0 {
                j -= 1;
            }
            bits[i] -= 2;
            bits[i - 1] += 1;
            bits[j + 1] += 2;
            bits[j] -= 1;
        }
        i -= 1;
    }
    // Drop the reserved symbol's code (the longest).
    let mut longest = 16;
    while bits[longest] == 0 {
        longest -= 1;
    }
    bits[longest] -= 1;
    let mut out = [0u8; 17];
    for l in 1..=16 {
        out[l] = bits[l] as u8;
    }
    // Symbols by code length, shortest first; the reserved one (17) left out.
    let mut values: Vec<u8> = (0..17u8).filter(|&s| size[s as usize] > 0).collect();
    values.sort_by_key(|&s| size[s as usize]);
    (out, values)
}

/// Each symbol's canonical code and length from BITS and HUFFVAL (T.81 Annex C).
fn canonical_codes(bits: &[u8; 17], values: &[u8]) -> [(u16, u8); 17] {
    let mut codes = [(0u16, 0u8); 17];
    let mut code = 0u32;
    let mut k = 0;
    for len in 1..=16u8 {
        for _ in 0..bits[len as usize] {
            codes[values[k] as usize] = (code as u16, len);
            code += 1;
            k += 1;
        }
        code <<= 1;
    }
    codes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_code_lengths_form_a_prefix_code_without_the_all_ones_word() {
        // Skewed frequencies (Fibonacci-like) that would need codes longer than 16 bits.
        let mut counts = [0u64; 17];
        let (mut a, mut b) = (1u64, 1u64);
        for c in &mut counts {
            *c = a;
            (a, b) = (b, a + b);
        }
        let (bits, values) = huffman_table(&counts);
        assert_eq!(values.len(), 17);
        assert_eq!(bits.iter().map(|&b| usize::from(b)).sum::<usize>(), 17);
        // Kraft sum below 1: a prefix code with a code point left over (the all-ones word).
        let kraft: f64 = (1..=16)
            .map(|l| f64::from(bits[l]) / f64::from(1 << l))
            .sum();
        assert!(kraft < 1.0, "Kraft sum {kraft}");
        let codes = canonical_codes(&bits, &values);
        for &(code, len) in &codes {
            assert!((1..=16).contains(&len));
            assert_ne!(u32::from(code), (1u32 << len) - 1, "an all-ones code");
        }
    }
}
