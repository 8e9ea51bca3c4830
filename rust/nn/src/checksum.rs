//! The weights checksum: SHA-256 (FIPS 180-4, RustCrypto's `sha2`) in the lower-case
//! hexadecimal form the manifest's `sha256` field uses.

use sha2::{Digest, Sha256};

/// Lower-case hexadecimal SHA-256 of `data` (the form the manifest's `sha256` uses).
///
/// ```
/// assert_eq!(
///     quadgain_nn::sha256_hex(b""),
///     "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
/// );
/// ```
#[must_use]
pub fn sha256_hex(data: &[u8]) -> String {
    use std::fmt::Write;
    Sha256::digest(data)
        .iter()
        .fold(String::with_capacity(64), |mut s, b| {
            let _ = write!(s, "{b:02x}");
            s
        })
}

#[cfg(test)]
mod tests {
    use super::sha256_hex;

    /// FIPS 180-4 example vectors (NIST CSRC "SHA256.pdf", "SHA256_2.pdf" and the
    /// one-million-`a` message), through the crate and the hex formatting.
    #[test]
    fn nist_vectors() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(
            sha256_hex(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
        );
        let million_a = vec![b'a'; 1_000_000];
        assert_eq!(
            sha256_hex(&million_a),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"
        );
    }
}
