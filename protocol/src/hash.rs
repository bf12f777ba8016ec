//! 64-bit FNV-1a, as `const fn`s: the joint-name hash of the
//! [`RobotDescription`](crate::plant_to_controller::RobotDescription) handshake.
//!
//! Not cryptographic; it lets the controller check in one comparison that the plant drives
//! the robot it was configured for.

/// FNV-1a 64-bit offset basis.
pub const FNV1A_64_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
/// FNV-1a 64-bit prime.
pub const FNV1A_64_PRIME: u64 = 0x0000_0100_0000_01b3;

/// Continues an FNV-1a 64-bit hash `state` over `bytes`.
#[must_use]
pub const fn fnv1a_64_extend(mut state: u64, bytes: &[u8]) -> u64 {
    let mut i = 0;
    while i < bytes.len() {
        state ^= bytes[i] as u64;
        state = state.wrapping_mul(FNV1A_64_PRIME);
        i += 1;
    }
    state
}

/// FNV-1a 64-bit hash of `bytes`.
///
/// ```
/// assert_eq!(protocol::hash::fnv1a_64(b""), 0xcbf29ce484222325);
/// assert_eq!(protocol::hash::fnv1a_64(b"foobar"), 0x85944171f73967e8);
/// ```
#[must_use]
pub const fn fnv1a_64(bytes: &[u8]) -> u64 {
    fnv1a_64_extend(FNV1A_64_OFFSET, bytes)
}

/// The hash of an ordered list of joint names: FNV-1a 64 over the UTF-8 bytes of each
/// name, each followed by one `0x00` byte (names cannot contain NUL, so `["ab", "c"]` and
/// `["a", "bc"]` differ). The order is the chain order, base first.
///
/// The controller computes it from its model's joint names and compares it with
/// [`RobotDescription::joint_names_hash`](crate::plant_to_controller::RobotDescription::joint_names_hash).
///
/// ```
/// use protocol::hash::joint_names_hash;
/// const H: u64 = joint_names_hash(&["shoulder", "elbow"]);
/// assert_ne!(H, joint_names_hash(&["elbow", "shoulder"]));
/// ```
#[must_use]
pub const fn joint_names_hash(names: &[&str]) -> u64 {
    let mut state = FNV1A_64_OFFSET;
    let mut i = 0;
    while i < names.len() {
        state = fnv1a_64_extend(state, names[i].as_bytes());
        state = fnv1a_64_extend(state, &[0]);
        i += 1;
    }
    state
}
