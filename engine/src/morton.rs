//! Morton (Z-order) keys: the one space-filling-curve key of the project. The engine sorts a
//! domain's facets by it (so an assembly chunk is a compact region) and the LDPM mesh
//! generator sorts its Delaunay insertion order by it.
//!
//! Callers quantise their coordinates to integer cells in `0..=`[`MORTON_MAX`] (each its own
//! way: the engine in a cube, the mesh generator per axis) and call [`morton_key`].

/// Bits per axis of a key (3 × 21 = 63 bits).
pub const MORTON_BITS: u32 = 21;

/// Largest cell coordinate per axis, 2²¹ − 1.
pub const MORTON_MAX: u64 = (1 << MORTON_BITS) - 1;

/// Spread the low 21 bits of `v` to every third bit (bit b goes to bit 3b).
#[inline]
fn spread(v: u64) -> u64 {
    let mut x = v & MORTON_MAX;
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// Morton key of the integer cell `[x, y, z]`: the low [`MORTON_BITS`] bits of each coordinate
/// interleaved, x in bit 0, y in bit 1, z in bit 2 (higher bits of a coordinate are dropped).
#[inline]
pub fn morton_key(cell: [u64; 3]) -> u64 {
    spread(cell[0]) | spread(cell[1]) << 1 | spread(cell[2]) << 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_interleave_x_first() {
        assert_eq!(morton_key([0, 0, 0]), 0);
        assert_eq!(morton_key([1, 0, 0]), 0b001);
        assert_eq!(morton_key([0, 1, 0]), 0b010);
        assert_eq!(morton_key([0, 0, 1]), 0b100);
        assert_eq!(morton_key([2, 0, 0]), 0b001_000);
        assert_eq!(morton_key([3, 3, 3]), 0b111_111);
        assert_eq!(morton_key([MORTON_MAX; 3]), (1u64 << 63) - 1);
        // Bits above the 21st are dropped.
        assert_eq!(morton_key([MORTON_MAX + 1, 0, 0]), 0);
    }

    #[test]
    fn each_bit_lands_at_three_times_its_place() {
        for b in 0..MORTON_BITS {
            for axis in 0..3 {
                let mut cell = [0; 3];
                cell[axis] = 1 << b;
                assert_eq!(morton_key(cell), 1 << (3 * b + axis as u32));
            }
        }
    }

    #[test]
    fn keys_order_the_octants_of_a_cube() {
        // Cells of the lower half in z come before every cell of the upper half.
        let h = 1u64 << (MORTON_BITS - 1);
        let low = morton_key([MORTON_MAX, MORTON_MAX, h - 1]);
        let high = morton_key([0, 0, h]);
        assert!(low < high);
    }
}
