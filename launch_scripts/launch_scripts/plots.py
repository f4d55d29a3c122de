"""Figures like the paper's: trajectory traces (Figs. 2, 5, 6) and rescues over time.

matplotlib with the Agg backend, so figures are drawn without a display.
"""
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROBOT_COLOURS = plt.get_cmap('tab10').colors


def draw_trajectories(ax, traj, title=''):
    """Draw a run's trajectories (one colour per robot), obstacles and survivors on ax, as the
    paper's Figs. 2, 5 and 6."""
    pos = traj['positions']
    size = 500
    for k in range(pos.shape[1]):
        ax.plot(pos[:, k, 0], pos[:, k, 1], '-', lw=0.6, color=ROBOT_COLOURS[k % 10], label=f'robot {k}')
    obstacles = traj['obstacles']
    if len(obstacles):
        ax.plot(obstacles[:, 0], obstacles[:, 1], 's', ms=2.5, color='gold', label='obstacles')
    surv = traj['survivors']
    if len(surv):
        rescued = surv[:, 4] == 1
        ax.plot(surv[rescued, 0], surv[rescued, 1], 'o', ms=4, color='blue', label='survivors (rescued)')
        ax.plot(surv[~rescued, 0], surv[~rescued, 1], 'o', ms=4, mfc='none', color='blue',
                label='survivors (lost)')
    ax.set_xlim(0, size)
    ax.set_ylim(size, 0)   # row 0 at the top, as in the paper's figures
    ax.set_aspect('equal')
    ax.set_xticks(range(0, size + 1, 100))
    ax.set_yticks(range(0, size + 1, 100))
    ax.grid(True, lw=0.2, color='0.8')
    if title:
        ax.set_title(title, fontsize=8)


def save_trajectories(traj, png_path, title=''):
    """traj: a trajectories.npz path, or a mapping with its arrays (positions, obstacles, survivors)."""
    if isinstance(traj, (str, bytes)) or hasattr(traj, '__fspath__'):
        traj = np.load(traj)
    fig, ax = plt.subplots(figsize=(5, 5), dpi=110)
    draw_trajectories(ax, traj, title)
    ax.legend(fontsize=5, loc='upper right')
    fig.tight_layout()
    fig.savefig(png_path)
    plt.close(fig)


def save_trajectory_grid(items, png_path, cols=3):
    """items: list of (npz_path, title)."""
    rows = (len(items) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 3.3 * rows), dpi=110, squeeze=False)
    for ax in axes.ravel():
        ax.axis('off')
    for ax, (path, title) in zip(axes.ravel(), items):
        ax.axis('on')
        draw_trajectories(ax, np.load(path), title)
        ax.tick_params(labelsize=5)
    fig.tight_layout()
    fig.savefig(png_path)
    plt.close(fig)


def save_rescue_curves(curves, max_steps, png_path, title='Survivors rescued over time'):
    """curves: {label: list of per-run sorted rescue steps lists}, each run with 15 survivors."""
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    grid = np.linspace(0, max_steps, 201)
    for label, runs in curves.items():
        if not runs:
            continue
        mean = np.mean([np.searchsorted(np.asarray(sorted(r)), grid, side='right') for r in runs], axis=0)
        ax.plot(grid, mean, label=label)
    ax.set_xlabel('step')
    ax.set_ylabel('survivors rescued (mean of runs)')
    ax.set_title(title, fontsize=9)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png_path)
    plt.close(fig)


def save_learned_weights(weights, png_path, title='Learned window model'):
    """The 51 weights of a learned knowledge file as two 5 x 5 images (the normalised credits of
    the window around an area, its off-map cells) and the constant: what the model looks for."""
    w = np.asarray(weights, dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(6.4, 3.2), dpi=110)
    for ax, part, name in ((axes[0], w[:25], 'weight of each window credit / window max'),
                           (axes[1], w[25:50], 'weight of each off-map cell')):
        lim = float(np.abs(part).max()) or 1.0
        im = ax.imshow(part.reshape(5, 5), cmap='RdBu_r', vmin=-lim, vmax=lim)
        for (r, c), v in np.ndenumerate(part.reshape(5, 5)):
            ax.text(c, r, f'{v:.2f}', ha='center', va='center', fontsize=6)
        ax.set_xticks(range(5), [str(d) for d in range(-2, 3)])
        ax.set_yticks(range(5), [str(d) for d in range(-2, 3)])
        ax.set_xlabel('column offset')
        ax.set_ylabel('row offset')
        ax.set_title(name, fontsize=7)
        fig.colorbar(im, ax=ax, shrink=0.7)
    fig.suptitle(f'{title} (constant {w[50]:.3f})', fontsize=8)
    fig.tight_layout()
    fig.savefig(png_path)
    plt.close(fig)
