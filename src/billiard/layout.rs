//! Where the balls are before a game: which of the room's balls are on the table, and where.

use glam::Vec2;

use super::room::{Room, Table};

/// One ball's place before the game.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallPlacement {
    /// On the table (simulated and rendered) or not (left out of both).
    pub visible: bool,
    /// Its centre on the felt, (x, z); kept while the ball is hidden, so that showing it again
    /// puts it back there.
    pub position: Vec2,
}

/// The balls before a game: one [`BallPlacement`] per ball of the room, by number.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub balls: Vec<BallPlacement>,
}

/// Why a layout cannot be played.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error("the layout has {found} balls, the room {expected}")]
    WrongCount { found: usize, expected: usize },
    #[error("ball {ball} is not wholly inside the playing area")]
    OffTable { ball: usize },
    #[error("ball {ball} overlaps ball {other}")]
    Overlap { ball: usize, other: usize },
}

impl Layout {
    /// The room's start: the balls that have a sphere in the room file are visible where it
    /// is; the others are hidden, at their [`Layout::rack_position`].
    #[must_use]
    pub fn of_room(room: &Room) -> Self {
        let balls = room
            .balls
            .iter()
            .enumerate()
            .map(|(i, b)| match b.start {
                Some(position) => BallPlacement { visible: true, position },
                None => BallPlacement { visible: false, position: Self::rack_position(&room.table, i) },
            })
            .collect();
        Self { balls }
    }

    /// Every ball of the room on the table, at its [`Layout::rack_position`].
    #[must_use]
    pub fn rack(room: &Room) -> Self {
        let balls = (0..room.balls.len()).map(|i| BallPlacement { visible: true, position: Self::rack_position(&room.table, i) }).collect();
        Self { balls }
    }

    /// A pool rack: ball 0 (the cue ball) on the head spot (a quarter of the playing area's
    /// length from its −x end, on the long axis), balls 1 to 15 in a triangle of five rows
    /// whose apex is on the foot spot (a quarter from the +x end), row by row from the apex,
    /// each row from −z to +z, touching balls 0.1 % of a radius apart. Ball numbers above 15
    /// do not exist ([`super::MAX_BALLS`]); they would share ball 15's place.
    #[must_use]
    pub fn rack_position(table: &Table, ball: usize) -> Vec2 {
        let centre = (table.playing_area_min + table.playing_area_max) * 0.5;
        let quarter = (table.playing_area_max.x - table.playing_area_min.x) * 0.25;
        if ball == 0 {
            return Vec2::new(centre.x - quarter, centre.y);
        }
        let foot = Vec2::new(centre.x + quarter, centre.y);
        let d = 2.0 * table.ball_radius * 1.001;
        let (mut row, mut first) = (0usize, 1usize);
        while ball >= first + row + 1 && row < 4 {
            first += row + 1;
            row += 1;
        }
        let k = ball.saturating_sub(first).min(row);
        let x = foot.x + row as f32 * d * 3f32.sqrt() * 0.5;
        let z = foot.y + (k as f32 - row as f32 * 0.5) * d;
        Vec2::new(x, z)
    }

    /// Checks that the layout fits the room: one placement per ball, every visible ball
    /// wholly inside the playing area, no two visible balls overlapping (touching is allowed).
    ///
    /// # Errors
    /// The first problem found, balls in number order.
    pub fn check(&self, room: &Room) -> Result<(), LayoutError> {
        if self.balls.len() != room.balls.len() {
            return Err(LayoutError::WrongCount { found: self.balls.len(), expected: room.balls.len() });
        }
        let table = &room.table;
        for (ball, b) in self.balls.iter().enumerate().filter(|(_, b)| b.visible) {
            if !table.holds(b.position) || !b.position.is_finite() {
                return Err(LayoutError::OffTable { ball });
            }
            for (other, o) in self.balls[..ball].iter().enumerate().filter(|(_, o)| o.visible) {
                if o.position.distance(b.position) < 2.0 * table.ball_radius {
                    return Err(LayoutError::Overlap { ball, other });
                }
            }
        }
        Ok(())
    }

    /// The visible balls' numbers, in order.
    #[must_use]
    pub fn visible(&self) -> Vec<usize> {
        (0..self.balls.len()).filter(|&i| self.balls[i].visible).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_full_rack_fits_the_standard_table_without_overlaps() {
        let room = Room::standard();
        let mut layout = Layout::of_room(room);
        assert_eq!(layout.visible(), [0, 1, 2, 3]);
        layout.check(room).unwrap();
        layout = Layout::rack(room);
        assert_eq!(layout.visible().len(), 16);
        layout.check(room).unwrap();
        // The rows: 1 | 2 3 | 4 5 6 | 7 8 9 10 | 11 .. 15.
        let x = |i| Layout::rack_position(&room.table, i).x;
        assert!(x(1) < x(2) && x(2) == x(3) && x(3) < x(4) && x(6) == x(4) && x(7) > x(6) && x(11) > x(10) && x(15) == x(11));
    }

    #[test]
    fn a_ball_off_the_table_or_on_another_is_refused() {
        let room = Room::standard();
        let mut layout = Layout::of_room(room);
        layout.balls[2].position = Vec2::new(98.0, 0.0);
        assert_eq!(layout.check(room), Err(LayoutError::OffTable { ball: 2 }));
        layout.balls[2].position = layout.balls[1].position + Vec2::new(5.0, 0.0);
        assert_eq!(layout.check(room), Err(LayoutError::Overlap { ball: 2, other: 1 }));
        layout.balls[2].visible = false;
        assert_eq!(layout.check(room), Ok(()));
    }
}
