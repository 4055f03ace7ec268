"""revisions: the re-plans of a plan from the vehicle's progress (position, SOC, time), numbered
1, 2, ... per plan.

Revision ID: 0003
Revises: 0002
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "revisions",
        sa.Column("plan_id", sa.String(64), primary_key=True),
        sa.Column("revision", sa.Integer, primary_key=True),
        sa.Column("created_at", sa.Float, nullable=False),
        sa.Column("request_json", sa.Text, nullable=False),
        sa.Column("revision_json", sa.Text, nullable=False),
    )


def downgrade() -> None:
    op.drop_table("revisions")
