use super::*;

fn image(width: u32, height: u32, f: impl Fn(u32, u32) -> Rgb) -> LinearImage {
    LinearImage {
        width,
        height,
        pixels: (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .map(|(x, y)| f(x, y))
            .collect(),
    }
}

fn close(a: f32, b: f32) -> bool {
    // Sums of at most 64² f32 values accumulated in f64: a few ulps.
    (a - b).abs() <= 1e-6 * b.abs().max(1.0)
}

#[test]
fn a_uniformly_doubled_image_has_ratio_two_relative_error_one_and_rmse_the_reference() {
    let b = image(8, 4, |_, _| Rgb::new(1.0, 2.0, 3.0));
    let a = image(8, 4, |_, _| Rgb::new(2.0, 4.0, 6.0));
    let c = compare(&a, &b, CompareMask::None).unwrap();
    assert_eq!((c.pixels, c.masked), (32, 0));
    // A − B = B everywhere, so RMSE = B, |ΔY|/Y = 1, and the ratio of means is 2.
    for k in 0..3 {
        assert!(close(c.rmse[k], (k + 1) as f32));
        assert!(close(c.ratio_of_means[k], 2.0));
    }
    assert!(close(c.mean_relative_error, 1.0));
}

#[test]
fn one_wrong_pixel_of_n_gives_rmse_d_over_root_n() {
    let b = image(10, 10, |_, _| Rgb::splat(0.5));
    let a = image(10, 10, |x, y| {
        if (x, y) == (3, 7) {
            Rgb::splat(0.5 + 2.0)
        } else {
            Rgb::splat(0.5)
        }
    });
    let c = compare(&a, &b, CompareMask::None).unwrap();
    // √(d²/N) with d = 2, N = 100; relative error 2/0.5 on one pixel of 100; means 0.5 + 2/100.
    assert!(close(c.rmse[0], 0.2));
    assert!(close(c.mean_relative_error, 4.0 / 100.0));
    assert!(close(c.ratio_of_means[1], 0.52 / 0.5));
}

#[test]
fn the_emitter_mask_leaves_out_the_bright_pixels_of_the_reference() {
    // A 6×6 reference with a 2×2 emitter (luminance 100) on a grey field; A differs only there.
    let lamp = |x: u32, y: u32| (2..4).contains(&x) && (0..2).contains(&y);
    let b = image(
        6,
        6,
        |x, y| if lamp(x, y) { Rgb::splat(100.0) } else { Rgb::splat(1.0) },
    );
    let a = image(6, 6, |x, y| if lamp(x, y) { Rgb::splat(50.0) } else { Rgb::splat(1.0) });
    let c = compare(&a, &b, CompareMask::Emitters).unwrap();
    assert_eq!((c.pixels, c.masked), (32, 4));
    assert_eq!(c.rmse, [0.0; 3]);
    assert_eq!(c.ratio_of_means, [1.0; 3]);
    // Without the mask the four pixels count: RMSE √(4·50²/36) = 50/3.
    assert!(close(compare(&a, &b, CompareMask::None).unwrap().rmse[0], 50.0 / 3.0));
}

#[test]
fn the_edge_mask_covers_a_step_and_nothing_far_from_it() {
    // A vertical step between columns 7 and 8 of a 16×8 image (luminance 1 | 4): the smoothed
    // values change only in columns 6..=9 (box of radius 1), so the marked steps lie there and
    // their dilation reaches columns 5..=10 at most; columns 0..=3 and 12..=15 stay.
    let b = image(16, 8, |x, _| Rgb::splat(if x < 8 { 1.0 } else { 4.0 }));
    let m = mask(&b, CompareMask::Edges);
    for y in 0..8 {
        for x in 0..16 {
            let marked = m[(y * 16 + x) as usize];
            if x <= 3 || x >= 12 {
                assert!(!marked, "({x}, {y}) is far from the step");
            }
            if x == 7 || x == 8 {
                assert!(marked, "({x}, {y}) is on the step");
            }
        }
    }
    // A flat image has no edges.
    assert!(!mask(&image(5, 5, |_, _| Rgb::ONE), CompareMask::Edges).contains(&true));
}

#[test]
fn images_of_different_sizes_are_refused_with_both_sizes() {
    let e = compare(
        &image(4, 4, |_, _| Rgb::ONE),
        &image(4, 5, |_, _| Rgb::ONE),
        CompareMask::None,
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "the images differ in size: 4×4 against 4×5");
}

#[test]
fn exr_reads_back_linear_and_png_through_the_srgb_curve() {
    let dir = std::env::temp_dir().join(format!("radiosity-compare-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let b = image(4, 3, |x, y| Rgb::new(x as f32 * 0.25, y as f32 * 3.5, 10.0));
    let exr = dir.join("b.exr");
    b.save(&exr, crate::render::Exposure::Auto).unwrap();
    assert_eq!(read_image(&exr).unwrap(), b);
    // 8-bit 188 is sRGB for linear ((188/255 + 0.055)/1.055)^2.4 ≈ 0.5029 (IEC 61966-2-1).
    let png = dir.join("grey.png");
    image::RgbImage::from_pixel(2, 2, image::Rgb([188, 188, 188]))
        .save(&png)
        .unwrap();
    let back = read_image(&png).unwrap();
    let want = ((188.0f32 / 255.0 + 0.055) / 1.055).powf(2.4);
    assert!((back.pixels[0].x - want).abs() < 1e-6 && (want - 0.5029).abs() < 1e-4);
    let missing = read_image(&dir.join("none.exr")).unwrap_err();
    assert!(missing.to_string().contains("none.exr"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_difference_picture_greys_masked_pixels_and_scales_to_the_largest_difference() {
    let lamp = |x: u32, y: u32| (x, y) == (0, 0);
    let b = image(
        8,
        8,
        |x, y| if lamp(x, y) { Rgb::splat(100.0) } else { Rgb::splat(1.0) },
    );
    let a = image(8, 8, |x, _| Rgb::splat(if x == 7 { 3.0 } else { 1.0 }));
    let c = compare(&a, &b, CompareMask::Emitters).unwrap();
    let img = difference_image(&a, &b, CompareMask::Emitters, &c);
    // 8 px → squares of 256/8 = 32 px from the 16 px margin.
    let at = |x: u32, y: u32| img.get_pixel(16 + 32 * x + 16, 16 + 32 * y + 16).0;
    assert_eq!(at(0, 0), [160, 160, 160]);
    assert_eq!(at(3, 3), crate::grid::colour_map(0.0));
    // Column 7 differs by 2, the 99th percentile of the kept differences, the top of the scale.
    assert_eq!(at(7, 3), crate::grid::colour_map(1.0));
}
