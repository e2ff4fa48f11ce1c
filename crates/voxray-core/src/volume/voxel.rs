//! The scalar types a grid may hold, kept native so no float copy of a volume is ever made.

/// A voxel scalar. The samplers read voxels through `to_f32`, so integer volumes stay at
/// their native width in memory (1, 2 or 4 bytes per voxel).
pub trait Voxel: Copy + Send + Sync + std::fmt::Debug + 'static {
    /// The numpy dtype name of this type.
    const NAME: &'static str;
    fn to_f32(self) -> f32;
    fn to_f64(self) -> f64;
}

macro_rules! voxel {
    ($t:ty, $name:expr) => {
        impl Voxel for $t {
            const NAME: &'static str = $name;
            #[inline(always)]
            fn to_f32(self) -> f32 {
                self as f32
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
        }
    };
}

voxel!(u8, "uint8");
voxel!(i8, "int8");
voxel!(u16, "uint16");
voxel!(i16, "int16");
voxel!(u32, "uint32");
voxel!(i32, "int32");
voxel!(f32, "float32");
voxel!(f64, "float64");
