//! Flood fill over a grid of cells.

/// 4-connected flood fill over an `nx` x `ny` grid of cells indexed `y * nx + x`, from
/// `seeds`. `enter(c)` decides whether the fill enters cell `c` and must mark it entered
/// (so it is entered once); the fill spreads from every entered cell to its 4 neighbours.
pub fn flood_fill(
    nx: usize,
    ny: usize,
    seeds: impl IntoIterator<Item = usize>,
    mut enter: impl FnMut(usize) -> bool,
) {
    let mut stack: Vec<usize> = seeds.into_iter().filter(|&c| enter(c)).collect();
    while let Some(c) = stack.pop() {
        let (x, y) = (c % nx, c / nx);
        if x > 0 && enter(c - 1) {
            stack.push(c - 1);
        }
        if x + 1 < nx && enter(c + 1) {
            stack.push(c + 1);
        }
        if y > 0 && enter(c - nx) {
            stack.push(c - nx);
        }
        if y + 1 < ny && enter(c + nx) {
            stack.push(c + nx);
        }
    }
}
