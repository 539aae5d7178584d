//! Error control for the invisible mark's payload: a CRC-16 to tell a real payload from noise,
//! and a rate-1/2, constraint-length-7 convolutional code (generators 171/133 octal, the
//! NASA/DVB code, zero-terminated) decoded with a soft-decision Viterbi decoder.
//!
//! 48 payload bits (`project_id` big-endian, then `segment`) + 16 CRC bits = 64 information
//! bits, + 6 tail bits, give [`CODED_BITS`] = 140 code bits.
//!
//! Must not know about pixels, frames or chips: it maps payloads to ±1 code bits and soft
//! code-bit evidence back to a payload, nothing else.

use super::Payload;

/// Information bits: 32 (project id) + 16 (segment) + 16 (CRC).
pub(crate) const INFO_BITS: usize = 64;
/// Memory of the convolutional code (constraint length 7).
const MEMORY: usize = 6;
/// Code bits carried by the mark.
pub(crate) const CODED_BITS: usize = 2 * (INFO_BITS + MEMORY);
const STATES: usize = 1 << MEMORY;
/// Generator polynomials (octal 171 and 133) over the 7-bit register `input << 6 | state`.
const G0: u32 = 0o171;
const G1: u32 = 0o133;

/// CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection, no xor-out).
pub(crate) fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes {
        crc ^= u16::from(b) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

fn payload_bytes(p: Payload) -> [u8; 6] {
    let id = p.project_id.to_be_bytes();
    let seg = p.segment.to_be_bytes();
    [id[0], id[1], id[2], id[3], seg[0], seg[1]]
}

/// The 64 information bits (payload then CRC), most significant bit first.
fn info_bits(p: Payload) -> [u8; INFO_BITS] {
    let bytes = payload_bytes(p);
    let crc = crc16(&bytes).to_be_bytes();
    let mut bits = [0u8; INFO_BITS];
    for (i, byte) in bytes.iter().chain(crc.iter()).enumerate() {
        for k in 0..8 {
            bits[i * 8 + k] = (byte >> (7 - k)) & 1;
        }
    }
    bits
}

fn parity(x: u32) -> u8 {
    (x.count_ones() & 1) as u8
}

/// Output bits of one encoder step from `state` (the last 6 inputs, newest in bit 5) with `input`.
fn branch(state: usize, input: u8) -> (u8, u8) {
    let reg = (u32::from(input) << MEMORY) | state as u32;
    (parity(reg & G0), parity(reg & G1))
}

fn next_state(state: usize, input: u8) -> usize {
    ((usize::from(input) << MEMORY) | state) >> 1
}

/// Encodes a payload as [`CODED_BITS`] antipodal code bits (+1 for a one, -1 for a zero).
pub(crate) fn encode(p: Payload) -> [i8; CODED_BITS] {
    let info = info_bits(p);
    let mut out = [0i8; CODED_BITS];
    let mut state = 0usize;
    for t in 0..INFO_BITS + MEMORY {
        let input = if t < INFO_BITS { info[t] } else { 0 };
        let (a, b) = branch(state, input);
        out[2 * t] = if a == 1 { 1 } else { -1 };
        out[2 * t + 1] = if b == 1 { 1 } else { -1 };
        state = next_state(state, input);
    }
    out
}

/// Soft-decision Viterbi decoding of [`CODED_BITS`] soft values (positive = "one" more likely;
/// any common scale), then the CRC check. `None` when the CRC does not match (or the input has
/// the wrong length or is not finite).
pub(crate) fn decode(soft: &[f32]) -> Option<Payload> {
    if soft.len() != CODED_BITS || soft.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut metric = [f32::NEG_INFINITY; STATES];
    metric[0] = 0.0;
    // decisions[t] bit s: which predecessor (low bit of the old state) won for new state s.
    let mut decisions = [0u64; INFO_BITS + MEMORY];
    for (t, decision) in decisions.iter_mut().enumerate() {
        let (s0, s1) = (soft[2 * t], soft[2 * t + 1]);
        let mut next = [f32::NEG_INFINITY; STATES];
        let mut bits = 0u64;
        for (ns, slot) in next.iter_mut().enumerate() {
            let input = (ns >> (MEMORY - 1)) as u8;
            if t >= INFO_BITS && input == 1 {
                continue; // tail bits are zero
            }
            let mut best = f32::NEG_INFINITY;
            let mut best_x = 0u64;
            for x in 0..2usize {
                let prev = ((ns & (STATES / 2 - 1)) << 1) | x;
                let m = metric[prev];
                if m == f32::NEG_INFINITY {
                    continue;
                }
                let (a, b) = branch(prev, input);
                let gain = if a == 1 { s0 } else { -s0 } + if b == 1 { s1 } else { -s1 };
                if m + gain > best {
                    best = m + gain;
                    best_x = x as u64;
                }
            }
            *slot = best;
            bits |= best_x << ns;
        }
        metric = next;
        *decision = bits;
    }
    // Trace back from the all-zero end state.
    let mut info = [0u8; INFO_BITS + MEMORY];
    let mut ns = 0usize;
    for t in (0..INFO_BITS + MEMORY).rev() {
        info[t] = (ns >> (MEMORY - 1)) as u8;
        let x = ((decisions[t] >> ns) & 1) as usize;
        ns = ((ns & (STATES / 2 - 1)) << 1) | x;
    }
    let mut bytes = [0u8; 8];
    for (i, byte) in bytes.iter_mut().enumerate() {
        for k in 0..8 {
            *byte = (*byte << 1) | info[i * 8 + k];
        }
    }
    let crc = u16::from_be_bytes([bytes[6], bytes[7]]);
    if crc16(&bytes[..6]) != crc {
        return None;
    }
    Some(Payload {
        project_id: u32::from_be_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
        segment: u16::from_be_bytes([bytes[4], bytes[5]]),
    })
}

#[cfg(test)]
mod tests {
    use super::super::prng::SplitMix64;
    use super::*;

    #[test]
    fn crc_matches_reference_check_value() {
        // CRC-16/CCITT-FALSE check value for "123456789".
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn clean_round_trip() {
        for p in [
            Payload {
                project_id: 0,
                segment: 0,
            },
            Payload {
                project_id: u32::MAX,
                segment: u16::MAX,
            },
            Payload {
                project_id: 0xDEAD_BEEF,
                segment: 7,
            },
        ] {
            let soft: Vec<f32> = encode(p).iter().map(|&b| f32::from(b)).collect();
            assert_eq!(decode(&soft), Some(p));
        }
    }

    #[test]
    fn corrects_hard_errors_and_noise() {
        let p = Payload {
            project_id: 123_456_789,
            segment: 42,
        };
        let code = encode(p);
        let mut rng = SplitMix64::new(99);
        // 8 scattered hard flips (burst-free) are well within the code's free distance 10.
        let mut soft: Vec<f32> = code.iter().map(|&b| f32::from(b)).collect();
        for k in 0..8 {
            soft[k * 17 + 3] = -soft[k * 17 + 3];
        }
        assert_eq!(decode(&soft), Some(p));
        // Gaussian noise at amplitude/sigma = 1.6 (Es/N0 about 1 dB): decodes nearly always.
        let mut ok = 0;
        for _ in 0..200 {
            let soft: Vec<f32> = code
                .iter()
                .map(|&b| f32::from(b) + rng.gaussian() as f32 / 1.6)
                .collect();
            if decode(&soft) == Some(p) {
                ok += 1;
            }
        }
        assert!(ok >= 190, "decoded {ok}/200");
    }

    #[test]
    fn noise_rarely_passes_the_crc() {
        let mut rng = SplitMix64::new(5);
        let mut passed = 0;
        for _ in 0..2000 {
            let soft: Vec<f32> = (0..CODED_BITS).map(|_| rng.gaussian() as f32).collect();
            if decode(&soft).is_some() {
                passed += 1;
            }
        }
        // Expected 2000 / 65536 = 0.03.
        assert!(passed <= 2, "{passed} of 2000 noise vectors passed the CRC");
    }

    #[test]
    fn rejects_bad_input() {
        assert_eq!(decode(&[1.0; 10]), None);
        let mut soft = [1.0f32; CODED_BITS];
        soft[3] = f32::NAN;
        assert_eq!(decode(&soft), None);
    }
}
