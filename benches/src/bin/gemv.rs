//! Matrix-vector products for callgrind: the runtime's hand kernel over a layer's blob bytes
//! against nalgebra's `gemv` over the same weights as an `f32` slice (the best case for
//! nalgebra: it cannot read the blob's little-endian bytes in place, so a robot would first
//! have to copy the weights into RAM, which the runtime never does).
//!
//! `gemv ENGINE ROWS COLS ZEROS ITERS`: ENGINE `hand` | `nalgebra`; the input has every
//! `ZEROS`-th element zero (0: none), as ReLU outputs have; `benches/nalgebra.sh` counts
//! instructions at two ITERS and divides the difference.
use nalgebra::{DMatrixView, DVectorView, DVectorViewMut};
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: gemv hand|nalgebra ROWS COLS ZEROS ITERS";
    let num = |i: usize| args.get(i).and_then(|s| s.parse::<usize>().ok()).unwrap_or_else(|| panic!("{usage}"));
    let (rows, cols, zeros, iters) = (num(2), num(3), num(4), num(5));
    let w: Vec<f32> = (0..rows * cols).map(|k| ((k * 7919 % 1000) as f32 - 500.0) * 1e-3).collect();
    let b: Vec<f32> = (0..cols).map(|j| j as f32 * 1e-2).collect();
    let x: Vec<f32> = (0..rows).map(|i| if zeros > 0 && i % zeros == 0 { 0.0 } else { (i as f32 * 0.37).sin() }).collect();
    let (wb, bb): (Vec<u8>, Vec<u8>) = (w.iter().flat_map(|v| v.to_le_bytes()).collect(), b.iter().flat_map(|v| v.to_le_bytes()).collect());
    let mut y = vec![0.0f32; cols];
    let mut sink = 0.0;
    for _ in 0..iters {
        match args[1].as_str() {
            "hand" => gnrel_runtime::kernel::dense(black_box(&wb), black_box(&bb), rows, cols, &[black_box(&x)], &mut y),
            "nalgebra" => {
                // Row-major rows × cols (row = input) is column-major cols × rows: Wᵀ.
                let wt = DMatrixView::from_slice(black_box(&w), cols, rows);
                y.copy_from_slice(black_box(&b));
                let mut yv = DVectorViewMut::from_slice(&mut y, cols);
                yv.gemv(1.0, &wt, &DVectorView::from_slice(black_box(&x), rows), 1.0);
            }
            _ => panic!("{usage}"),
        }
        sink += y[0];
    }
    println!("{sink}");
}
