//! Reference of the `upscale` stage (`glsl/upscale.comp`): bilinear interpolation of the made
//! image at each shown pixel's centre, in f32 with the kernel's order of operations (tests
//! state the bound).

/// The `shown` image (`shown_width` x `shown_height`, row by row) from `made` (`width` x
/// `height`).
pub fn upscale(made: &[[f32; 4]], width: u32, height: u32, shown_width: u32, shown_height: u32) -> Vec<[f32; 4]> {
    let scale = [width as f32 / shown_width as f32, height as f32 / shown_height as f32];
    let last = [(width - 1) as f32, (height - 1) as f32];
    let at = |i: usize, x: u32| (((x as f32 + 0.5) * scale[i] - 0.5).max(0.0)).min(last[i]);
    let texel = |x: u32, y: u32| made[(y * width + x) as usize];
    let mut shown = Vec::with_capacity(shown_width as usize * shown_height as usize);
    for y in 0..shown_height {
        let ay = at(1, y);
        let y0 = ay as u32;
        let y1 = (y0 + 1).min(height - 1);
        let fy = ay - y0 as f32;
        for x in 0..shown_width {
            let ax = at(0, x);
            let x0 = ax as u32;
            let x1 = (x0 + 1).min(width - 1);
            let fx = ax - x0 as f32;
            let (c00, c10, c01, c11) = (texel(x0, y0), texel(x1, y0), texel(x0, y1), texel(x1, y1));
            shown.push(std::array::from_fn(|c| {
                let top = c00[c] + fx * (c10[c] - c00[c]);
                let bottom = c01[c] + fx * (c11[c] - c01[c]);
                top + fy * (bottom - top)
            }));
        }
    }
    shown
}

#[cfg(test)]
mod tests {
    use super::upscale;

    #[test]
    fn an_image_of_the_same_size_stays_as_it_is_and_a_ramp_stays_a_ramp() {
        let (w, h) = (7u32, 5u32);
        let made: Vec<[f32; 4]> = (0..w * h).map(|i| [(i % w) as f32, (i / w) as f32, 0.25, 1.0]).collect();
        assert_eq!(upscale(&made, w, h, w, h), made);
        // Shown at 3x: inside the made pixels' centres a linear ramp is interpolated exactly;
        // outside them it is clamped to the edge pixel.
        let shown = upscale(&made, w, h, 3 * w, 3 * h);
        for y in 0..3 * h {
            for x in 0..3 * w {
                let at = |n: u32, i: u32| ((i as f32 + 0.5) / 3.0 - 0.5).clamp(0.0, (n - 1) as f32);
                let p = shown[(y * 3 * w + x) as usize];
                assert!((p[0] - at(w, x)).abs() < 1e-5 && (p[1] - at(h, y)).abs() < 1e-5, "pixel {x},{y}: {p:?}");
                assert_eq!([p[2], p[3]], [0.25, 1.0]);
            }
        }
    }

    #[test]
    fn the_made_size_divides_each_side_and_keeps_a_pixel() {
        use crate::framed::upscale::made_size;
        assert_eq!(made_size((512, 512), 2.131), (240, 240));
        assert_eq!(made_size((1024, 768), 3.406), (301, 225));
        assert_eq!(made_size((512, 384), 1.0), (512, 384));
        assert_eq!(made_size((3, 1), 8.0), (1, 1));
    }
}
