//! The image-convention flags shared by the commands that read 2D points.
//! It owns the flags only; what a convention means, and converting between two, is wingfit-core's
//! `ImageConvention`.

use clap::ValueEnum;
use wingfit_core::capture::{ImageConvention, Origin, PixelCenter};

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum OriginArg {
    TopLeft,
    BottomLeft,
}

#[derive(Debug, Clone, Copy, clap::Args)]
pub struct ConventionArgs {
    /// Image origin of the 2D points (and so of the DLT coefficients made from them).
    #[arg(long, value_enum, default_value = "top-left")]
    pub origin: OriginArg,
    /// Coordinate of the first pixel's centre: 0 (OpenCV, Python) or 1 (MATLAB).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=1))]
    pub pixel_center: u8,
}

impl ConventionArgs {
    pub fn convention(&self) -> ImageConvention {
        ImageConvention {
            origin: match self.origin {
                OriginArg::TopLeft => Origin::TopLeft,
                OriginArg::BottomLeft => Origin::BottomLeft,
            },
            pixel_center: if self.pixel_center == 1 {
                PixelCenter::One
            } else {
                PixelCenter::Zero
            },
        }
    }
}
