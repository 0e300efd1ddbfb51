// Draws the maze on a canvas: walls, free cells, the target (a plus) and the agent (a disc,
// in the blink colour right after a wall bump). Layout and colours come from the server,
// which takes them from the games package (games.specs), the same source as the Python env.

export class MazeView {
  constructor(canvas, maze) {
    this.canvas = canvas;
    this.maze = maze;
    this.rows = maze.layout.length;
    this.cols = maze.layout[0].length;
    this.colours = maze.colours;
    this.agent = maze.start.slice();
    this.blinking = false;
    canvas.dataset.rows = String(this.rows);
    canvas.dataset.cols = String(this.cols);
    this.resize();
  }

  resize() {
    const available = Math.min(window.innerWidth - 32, window.innerHeight - 220, 520);
    const cssCell = Math.max(16, Math.floor(available / Math.max(this.rows, this.cols)));
    const ratio = window.devicePixelRatio || 1;
    this.cell = Math.round(cssCell * ratio);
    this.canvas.width = this.cell * this.cols;
    this.canvas.height = this.cell * this.rows;
    this.canvas.style.width = `${cssCell * this.cols}px`;
    this.canvas.style.height = `${cssCell * this.rows}px`;
    this.context = this.canvas.getContext("2d", { alpha: false });
    this.draw();
  }

  place(cell, { blink = false } = {}) {
    this.agent = cell.slice();
    this.blinking = blink;
    this.draw();
  }

  draw() {
    const g = this.context;
    const c = this.cell;
    for (let r = 0; r < this.rows; r += 1) {
      for (let k = 0; k < this.cols; k += 1) {
        g.fillStyle = this.maze.layout[r][k] === "1" ? this.colours.free : this.colours.wall;
        g.fillRect(k * c, r * c, c, c);
      }
    }
    g.strokeStyle = this.colours.grid || "#c8c8c0";
    g.lineWidth = Math.max(1, Math.round(c / 32));
    for (let r = 0; r < this.rows; r += 1) {
      for (let k = 0; k < this.cols; k += 1) {
        if (this.maze.layout[r][k] === "1") g.strokeRect(k * c + 0.5, r * c + 0.5, c - 1, c - 1);
      }
    }
    const [tr, tc] = this.maze.target;
    const bar = Math.max(2, Math.round(c / 5));
    const margin = Math.round(c / 6);
    g.fillStyle = this.colours.target;
    g.fillRect(tc * c + margin, tr * c + (c - bar) / 2, c - 2 * margin, bar);
    g.fillRect(tc * c + (c - bar) / 2, tr * c + margin, bar, c - 2 * margin);
    const [ar, ac] = this.agent;
    g.fillStyle = this.blinking ? this.colours.blink : this.colours.agent;
    g.beginPath();
    g.arc(ac * c + c / 2, ar * c + c / 2, c * 0.36, 0, 2 * Math.PI);
    g.fill();
  }
}
