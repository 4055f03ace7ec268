"""batch planning (issue #29 item 3): the per-trip rows of a batch job (``POST /v1/batches``),
one per trip, keyed by the batch's job id and the trip's index in the request. The batch job
itself is a row of ``jobs`` (kind ``batch``).

Additive: a new table, nothing else changes.

Revision ID: 0010
Revises: 0009
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "batch_rows",
        sa.Column("batch_id", sa.String(64), primary_key=True),
        sa.Column("idx", sa.Integer, primary_key=True, autoincrement=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("row_json", sa.Text, nullable=False),
    )


def downgrade() -> None:
    op.drop_table("batch_rows")
